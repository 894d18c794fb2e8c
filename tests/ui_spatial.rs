//! Compile-fail tests of spatial `cog_mechanism!` inputs and URDF imports: one small file per
//! error in `tests/ui_spatial/` (with the URDF it reads), each with the expected compiler output
//! in its `.stderr`. URDF paths are relative to trybuild's project directory
//! (`target/tests/trybuild/cogdyn/`), hence the `../../../../`.
//!
//! After changing a message: `TRYBUILD=overwrite cargo test --test ui_spatial`, then review the diff.

#[test]
fn ui_spatial() {
    let t = trybuild::TestCases::new();
    t.compile_fail("tests/ui_spatial/*.rs");
}
