//! Unit tests of the spatial front end on `proc_macro2` tokens.

use quote::quote;

#[test]
fn dispatch_rule() {
    assert!(super::is_spatial(
        &quote! { pub struct A; spatial; link a {} }
    ));
    assert!(super::is_spatial(&quote! { /// doc
    pub struct A; /// doc
    urdf: "x.urdf"; }));
    assert!(!super::is_spatial(&quote! { pub struct A; param g = 0.0; }));
    assert!(!super::is_spatial(
        &quote! { pub struct A; link spatial {} }
    ));
}

/// A two-link spatial arm, as the tests in `tests/` write it.
fn arm() -> proc_macro2::TokenStream {
    quote! {
        pub struct Arm;
        spatial;
        param g = 9.81;
        gravity: [0.0, 0.0, -g];
        link l1 { mass: 1.0, inertia: [0.01, 0.02, 0.03], cog: [0.1, 0.0, 0.0] }
        link l2 { mass: 0.5, inertia: [0.01, 0.0, 0.0, 0.01, 0.0, 0.02], cog: [0.0, 0.1, 0.0] }
        joint j1: revolute { parent: ground, child: l1, axis: [0.0, 0.0, 1.0] }
        joint j2: revolute { parent: l1, child: l2, xyz: [0.2, 0.0, 0.0], rpy: [PI / 2.0, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
        frame tip { link: l2, xyz: [0.0, 0.2, 0.0] }
    }
}

#[test]
fn dump_spatial_arm() {
    let out = super::expand(arm());
    let text = out.to_string();
    assert!(!text.contains("compile_error"), "{text}");
    if let Ok(path) = std::env::var("COGDYN_SPATIAL_DUMP") {
        std::fs::write(path, text).unwrap();
    }
}
