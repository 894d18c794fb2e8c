//! Spatial (3D) mechanisms: the `spatial;` language and URDF import.
//!
//! # Which front end
//!
//! `cog_mechanism!` routes its input here when one of its items (in any position) is
//! `spatial;` or `urdf: …;`. Everything else is the planar language.
//!
//! # The language
//!
//! ```text
//! pub struct Name;                      header, as in the planar language
//! spatial;                              (or `urdf: "path";`; any position)
//! param g = 9.81;                       runtime parameter (a public field with a default)
//! gravity: [0.0, 0.0, -g];              world frame; default zero (DSL) or [0, 0, −9.81] (URDF)
//! link NAME { mass: S, inertia: [ixx, iyy, izz] | [ixx, ixy, ixz, iyy, iyz, izz], cog: [x, y, z] }
//! joint NAME: revolute | prismatic | fixed {
//!     parent: LINK | ground, child: LINK, xyz: [..], rpy: [..], axis: [..] }
//! joint NAME: spherical { parent: LINK | ground, child: LINK, xyz: [..], rpy: [..] }
//!                                       a ball joint: a unit quaternion in q, ω (child frame) in v
//! joint NAME: free { child: LINK }       a floating base: position and quaternion in q
//! frame NAME { link: LINK, xyz: [..], rpy: [..] }
//! loop NAME: revolute | spherical | prismatic | fixed {   a loop-closing joint of the tree
//!     parent: LINK | ground, child: LINK, xyz: [..], rpy: [..], child_xyz: [..],
//!     axis: [..],                       (revolute, prismatic)
//!     child_axis: [..],                 (revolute)
//!     child_rpy: [..] }                 (prismatic, fixed: the child's joint frame)
//! joint NAME: revolute { …, active }     a flag: an actuator (meaningful with loops only)
//! joint NAME: revolute { …, independent } a flag: a coordinate of the closed mechanism
//!
//! urdf: "models/robot.urdf";            relative to the calling crate's CARGO_MANIFEST_DIR
//! root: "base_link";                    default: the file's one root link
//! tip: "tool0";  tips: [a, b];          keep only the paths root → tips (default: everything)
//! actuated: [j1, j2, …];                the coordinates (default: every movable, non-mimic joint);
//!                                       with `loop` items: the actuators (the rest stay passive)
//! lock: { j: 0.0, "j-7": 0.02 };        locked joints and their values (others at 0)
//! frames: [tool0, …];                   named frames = URDF link frames (default: tips, or leaves)
//! ```
//!
//! Values are the planar language's (`crate::frontend::values`): numbers, parameters, `PI`,
//! `+ − * /`, `sin`, `cos`, `sqrt`, `atan2`, finite with the parameter defaults; placements and
//! axes must not use parameters. `#[cogdyn(max_statements = N)]` on the header splits long
//! kernels, as in the planar language. A syntax error in one item is reported and parsing
//! resumes at the next item, so every broken item is reported in one build. DSL inertias must
//! belong to a rigid body (positive principal moments obeying the triangle inequality); URDF
//! inertias are taken as written, but every moving body's merged inertia must be positive
//! semi-definite.
//!
//! # Closed loops
//!
//! `loop` items close loops in the tree (in the DSL, or next to `urdf:`, naming the file's
//! links), as the planar language's implicit closure does: the tree's kernels become the cut
//! tree's (`tree_mass_matrix`, `tree_inverse_dynamics`, …, every coordinate of the tree) and the
//! closed mechanism's API is the planar one (`assemble`, `solve`, `velocity_map`,
//! `joint_motion`, `mass_matrix_at`, `bias_at`, `generalized_forces_at`, `actuator_map`,
//! `inverse_dynamics_at` with weighted minimum-norm torques, `null_space_at`,
//! `forward_dynamics_at`, `constraint_forces_at`, `kinetic_energy_at`, `impl LoopKernels` and
//! `impl Mechanism` in the independent coordinates), on `cogdyn::closed`.
//!
//! - The joint frame on the parent is `T(xyz)·R(rpy)` in the parent link frame; the joint point
//!   on the child is `child_xyz` in the child link frame. A revolute loop's axis is `axis` in
//!   the joint frame on the parent, and `child_axis` in the child link frame (default: the
//!   joint axis's components in the parent link frame, `R(rpy)·axis`, i.e. the child frame
//!   parallel to the parent's at assembly).
//! - Residual rows, parent minus child: `R_Pᵀ (p_a − p_b)` (3 rows: the points coincide,
//!   along the axes of the parent's joint frame, so that a row made redundant only by a moving
//!   frame, such as the out-of-plane gap of a planar loop on a turntable, vanishes identically) and,
//!   revolute, `(R_P e_k)·(R_C u_c)` for two unit vectors `e_1`, `e_2` perpendicular to the
//!   axis in the joint frame (2 rows: the child's axis has no component across the parent's);
//!   prismatic, the two gaps across the axis and the three twists `e_y·c_z`, `e_z·c_x`,
//!   `e_x·c_y` of the joint frames (`c_k` the child joint frame's axes, `child_rpy`); fixed,
//!   the three gaps and the three twists.
//!   `Φ_θ` and `(d/dt Φ_θ) θ̇` follow by the tree's structured rules (the points' geometric
//!   Jacobians and `J̇ θ̇`, `ė = ω_P × e` for the joint frame's axes; `d/dt (e·u) =
//!   (u × e)·(ω_C − ω_P)` for the axis rows), checked
//!   against scalar differentiation of the rows in the unit tests. Rows that vanish
//!   identically (value and gradient zero at three pseudo-random configurations) are dropped:
//!   with all axes parallel, the out-of-plane rows of a revolute loop constrain nothing, and
//!   the mechanism is the planar one. `LOOP_ROWS` names the kept rows (the entries of
//!   `constraint_forces_at`).
//!   Rows that depend on the others wherever the loops close (over-constrained linkages) are
//!   dropped too: [`crate::rank`] closes the loops numerically and takes the rank there.
//! - Degrees of freedom = tree coordinates − kept rows; the
//!   independent coordinates `θa` are the joints marked `independent` (exactly `DOF`), else
//!   the first `DOF` joints marked `active` (coordinate order), and the actuators are every
//!   `active` joint (none: a passive mechanism). Without `independent`, fewer actuators than
//!   `DOF` is a compile error on the last loop; `DOF ≤ 0` always is.
//! - Next to a URDF, `actuated: [..]` names the actuators and, unlike a tree import, does not
//!   lock the other joints: they stay passive coordinates of the cut tree (`lock` still locks).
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
//! [`model`] (locking, merging) → [`kin`] (symbolic kinematics, the paper's world-frame forms) and
//! [`link_frame`] (the link-frame recursions the dynamics kernels use) → [`codegen`] (code).

mod build;
mod codegen;
mod coriolis;
mod kin;
mod link_frame;
mod model;
mod parse;
mod rnea_derivatives;
mod urdf;
mod xml;

#[cfg(test)]
mod tests;

use proc_macro2::{TokenStream, TokenTree};
use quote::ToTokens;

/// Whether `input` is a spatial definition: some item (in any position, so that
/// `param g = 9.81;` may come first) is `spatial;` or `urdf: …;`.
pub fn is_spatial(input: &TokenStream) -> bool {
    use proc_macro2::Delimiter;
    let tokens: Vec<TokenTree> = input.clone().into_iter().collect();
    // The header ends at the first `;` after `struct Name`.
    let Some(s) = tokens
        .iter()
        .position(|t| matches!(t, TokenTree::Ident(i) if i == "struct"))
    else {
        return false;
    };
    let Some(end) = tokens[s..]
        .iter()
        .position(|t| matches!(t, TokenTree::Punct(p) if p.as_char() == ';'))
    else {
        return false;
    };
    let mut at_item_start = true;
    let mut i = s + end + 1;
    while i < tokens.len() {
        let t = &tokens[i];
        if at_item_start {
            // Outer attributes `# [...]` keep the item start.
            if matches!(t, TokenTree::Punct(p) if p.as_char() == '#')
                && matches!(tokens.get(i + 1), Some(TokenTree::Group(_)))
            {
                i += 2;
                continue;
            }
            if let (TokenTree::Ident(k), Some(TokenTree::Punct(p))) = (t, tokens.get(i + 1))
                && ((k == "spatial" && p.as_char() == ';') || (k == "urdf" && p.as_char() == ':'))
            {
                return true;
            }
        }
        at_item_start = match t {
            TokenTree::Punct(p) => p.as_char() == ';',
            TokenTree::Group(g) => g.delimiter() == Delimiter::Brace,
            _ => false,
        };
        i += 1;
    }
    false
}

/// The spatial macro on `proc_macro2` tokens.
pub fn expand(input: TokenStream) -> TokenStream {
    let parsed = match syn::parse2::<parse::Input>(input) {
        Ok(p) => p,
        Err(e) => return e.into_compile_error(),
    };
    match build::build(&parsed).and_then(|m| codegen::generate(&m)) {
        Ok(out) => out,
        Err(e) => {
            let vis = parsed.vis.to_token_stream();
            let name =
                crate::frontend::naming::user_ident(&crate::frontend::naming::name(&parsed.name));
            let mut out = e.into_compile_error();
            // A placeholder keeps one error from cascading into "cannot find type".
            out.extend(crate::codegen::fallback(&vis, &name));
            out
        }
    }
}
