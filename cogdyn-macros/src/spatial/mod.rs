//! Spatial (3D) mechanisms: the `spatial;` language and URDF import.
//!
//! # Which front end
//!
//! `cog_mechanism!` routes its input here when the first item after the header
//! (`pub struct Name;`), doc comments and attributes skipped, is `spatial;` or `urdf: …;`.
//! Everything else is the planar language.
//!
//! # The language
//!
//! ```text
//! pub struct Name;                      header, as in the planar language
//! spatial;                              (or `urdf: "path";` first)
//! param g = 9.81;                       runtime parameter (a public field with a default)
//! gravity: [0.0, 0.0, -g];              world frame; default zero (DSL) or [0, 0, −9.81] (URDF)
//! link NAME { mass: S, inertia: [ixx, iyy, izz] | [ixx, ixy, ixz, iyy, iyz, izz], cog: [x, y, z] }
//! joint NAME: revolute | prismatic | fixed {
//!     parent: LINK | ground, child: LINK, xyz: [..], rpy: [..], axis: [..] }
//! frame NAME { link: LINK, xyz: [..], rpy: [..] }
//!
//! urdf: "models/robot.urdf";            relative to the calling crate's CARGO_MANIFEST_DIR
//! root: "base_link";                    default: the file's one root link
//! tip: "tool0";  tips: [a, b];          keep only the paths root → tips (default: everything)
//! actuated: [j1, j2, …];                the coordinates (default: every movable, non-mimic joint)
//! lock: { j: 0.0, "j-7": 0.02 };        locked joints and their values (others at 0)
//! frames: [tool0, …];                   named frames = URDF link frames (default: tips, or leaves)
//! ```
//!
//! URDF `<mimic>` joints follow their master, `θ = multiplier·θ_master + offset`, without a
//! coordinate of their own (unless locked with `lock`); their columns are added to the master's
//! in `G`, `J` and `H`, and their torques to the master's generalized force.
//!
//! Inertias are about the COG in the link frame (URDF: in the `<inertial>` frame, rotated
//! here). The child frame of a joint is `T(xyz)·Rz(yaw)·Ry(pitch)·Rx(roll)·R(axis, θ)`
//! (revolute) or `…·T(θ·axis)` (prismatic), URDF's convention. Fixed and locked joints are merged
//! into the parent body at compile time (mass, COG and inertia by the parallel-axis theorem).
//!
//! Phases: [`parse`] (syntax) → [`build`] (names, values, URDF via [`urdf`] and [`xml`]) →
//! [`model`] (locking, merging) → [`kin`] (symbolic kinematics and dynamics) → [`codegen`] (code).

mod build;
mod codegen;
mod kin;
mod model;
mod parse;
mod urdf;
mod xml;

#[cfg(test)]
mod tests;

use proc_macro2::{TokenStream, TokenTree};
use quote::quote;

/// Whether `input` is a spatial definition (see the module docs for the rule).
pub fn is_spatial(input: &TokenStream) -> bool {
    let tokens: Vec<TokenTree> = input.clone().into_iter().collect();
    // The header ends at the first `;` after `struct Name`.
    let Some(s) = tokens
        .iter()
        .position(|t| matches!(t, TokenTree::Ident(i) if i == "struct"))
    else {
        return false;
    };
    let mut i = s + 1;
    while i < tokens.len() && !matches!(&tokens[i], TokenTree::Punct(p) if p.as_char() == ';') {
        i += 1;
    }
    i += 1;
    // Skip outer attributes `# [...]`.
    while i + 1 < tokens.len()
        && matches!(&tokens[i], TokenTree::Punct(p) if p.as_char() == '#')
        && matches!(&tokens[i + 1], TokenTree::Group(_))
    {
        i += 2;
    }
    match (tokens.get(i), tokens.get(i + 1)) {
        (Some(TokenTree::Ident(k)), Some(TokenTree::Punct(p))) => {
            (k == "spatial" && p.as_char() == ';') || (k == "urdf" && p.as_char() == ':')
        }
        _ => false,
    }
}

/// The spatial macro on `proc_macro2` tokens.
pub fn expand(input: TokenStream) -> TokenStream {
    let parsed = match syn::parse2::<parse::Input>(input) {
        Ok(p) => p,
        Err(e) => return e.into_compile_error(),
    };
    match build::build(&parsed) {
        Ok(m) => codegen::generate(&m),
        Err(e) => {
            let (vis, name) = (&parsed.vis, &parsed.name);
            let mut out = e.into_compile_error();
            // A placeholder keeps one error from cascading into "cannot find type".
            out.extend(quote!(#vis struct #name<T = f64>(::core::marker::PhantomData<T>);));
            out
        }
    }
}
