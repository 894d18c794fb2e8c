//! Compile-fail tests of `cog_mechanism!`: one small file per error in `tests/ui/`, each with the
//! expected compiler output (message and caret under the offending token) in its `.stderr`.
//!
//! After changing a message: `TRYBUILD=overwrite cargo test --test ui`, then review the diff.

#[test]
fn ui() {
    let t = trybuild::TestCases::new();
    t.compile_fail("tests/ui/*.rs");
}
