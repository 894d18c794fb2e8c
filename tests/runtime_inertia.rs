//! `#[cogdyn(inertial_parameters = runtime)]`: the inertial parameters as a runtime field.
//!
//! Independent references:
//! - a second mechanism with the same geometry and *other constant* mass properties (the
//!   constant pipeline, itself checked against Pinocchio): the runtime mechanism given that
//!   mechanism's `inertial_parameters()` must reproduce every kernel of it;
//! - linearity: `τ(π) = Y(q, q̇, q̈)·π` for parameters that no definition had, with `Y` (which does
//!   not depend on `π`) checked against Pinocchio in `tests/spatial_pinocchio.rs`, and `H(π)`'s
//!   columns as `Y(q, 0, e_j)·π − Y(q, 0, 0)·π`;
//! - physics identities at those parameters: `H` symmetric positive definite, `T = ½ q̇ᵀ H q̇`,
//!   the forward/inverse round trip.
//!
//! The URDF imports with runtime parameters are compared against Pinocchio in
//! `tests/spatial_pinocchio.rs`.

mod spatial_common;

use cogdyn::cog_mechanism;
use cogdyn::nalgebra::{SMatrix, SVector};
use spatial_common::{Rng, assert_close};

/// One geometry (the tree of `tests/spatial_checks.rs`: yaw, a pitch placed with rpy, a slide
/// along a skewed axis with a tool fixed to it, a branch about a diagonal axis) with the link
/// lines given, or with that file's.
macro_rules! tree4 {
    // The mass properties of `tests/spatial_checks.rs`.
    ($(#[$attr:meta])* $name:ident) => {
        tree4! {
            $(#[$attr])*
            $name {
                link base { mass: 2.0, inertia: [0.02, 0.001, -0.002, 0.03, 0.0015, 0.025], cog: [0.01, 0.02, 0.1] }
                link upper { mass: 1.2, inertia: [0.011, 0.0, 0.0, 0.012, 0.0, 0.005], cog: [0.0, 0.0, 0.15] }
                link slider { mass: 0.4, inertia: [0.001, 0.002, 0.0015], cog: [0.02, 0.0, 0.0] }
                link side { mass: 0.7, inertia: [0.004, 0.0003, 0.0, 0.005, 0.0, 0.006], cog: [0.05, 0.01, -0.02] }
                link tool { mass: 0.3, inertia: [0.0005, 0.0006, 0.0007], cog: [0.0, 0.0, 0.03] }
            }
        }
    };
    ($(#[$attr:meta])* $name:ident { $($links:tt)* }) => {
        cog_mechanism! {
            $(#[$attr])*
            pub struct $name;
            spatial;
            gravity: [0.0, 0.0, -9.81];
            $($links)*
            joint yaw: revolute { parent: ground, child: base, xyz: [0.0, 0.0, 0.1], axis: [0.0, 0.0, 1.0] }
            joint pitch: revolute { parent: base, child: upper, xyz: [0.0, 0.05, 0.2], rpy: [PI / 2.0, 0.0, 0.3], axis: [0.0, 0.0, 1.0] }
            joint extend: prismatic { parent: upper, child: slider, xyz: [0.0, 0.0, 0.3], rpy: [0.1, -0.2, 0.4], axis: [0.0, 0.6, 0.8] }
            joint branch: revolute { parent: base, child: side, xyz: [0.1, 0.0, 0.15], rpy: [0.0, PI / 2.0, 0.0], axis: [1.0, 1.0, 0.0] }
            joint mount: fixed { parent: slider, child: tool, xyz: [0.05, 0.0, 0.0], rpy: [0.0, 0.0, PI / 2.0] }
            frame tcp { link: tool, xyz: [0.0, 0.0, 0.08] }
        }
    };
}

tree4! {
    /// The mass properties of `tests/spatial_checks.rs`, kept as a runtime field.
    #[cogdyn(inertial_parameters = runtime)]
    Tree4Runtime
}

tree4! {
    /// The same mass properties folded into the kernels as constants.
    Tree4Const
}

tree4! {
    /// Runtime parameters without the derivative and regressor methods: the field, its accessor
    /// and its check are still there.
    #[cogdyn(inertial_parameters = runtime, derivatives = false)]
    Tree4Lean
}

tree4! {
    /// Other mass properties (every link heavier or lighter, COGs elsewhere, other products of
    /// inertia), as constants.
    Tree4Other {
        link base { mass: 3.5, inertia: [0.05, -0.004, 0.003, 0.04, 0.002, 0.06], cog: [-0.03, 0.01, 0.2] }
        link upper { mass: 0.6, inertia: [0.02, 0.001, 0.0, 0.015, -0.002, 0.009], cog: [0.04, -0.02, 0.25] }
        link slider { mass: 1.1, inertia: [0.003, 0.004, 0.002], cog: [0.0, 0.05, -0.01] }
        link side { mass: 0.25, inertia: [0.001, 0.0, 0.0002, 0.002, 0.0, 0.0025], cog: [0.1, -0.03, 0.04] }
        link tool { mass: 0.9, inertia: [0.002, 0.0025, 0.0015], cog: [0.02, 0.01, 0.06] }
    }
}

/// Every kernel of `a` against the same kernel of `b` at random states.
macro_rules! same_kernels {
    ($a:expr, $b:expr, $tol:expr) => {{
        let (a, b) = (&$a, &$b);
        let mut rng = Rng(23);
        for _ in 0..6 {
            let q: SVector<f64, 4> = rng.vector(1.5);
            let qd: SVector<f64, 4> = rng.vector(2.0);
            let qdd: SVector<f64, 4> = rng.vector(3.0);
            let tau: SVector<f64, 4> = rng.vector(5.0);
            let t = $tol;
            assert_close(
                &a.inverse_dynamics(&q, &qd, &qdd),
                &b.inverse_dynamics(&q, &qd, &qdd),
                t,
                "τ",
            );
            assert_close(&a.mass_matrix(&q), &b.mass_matrix(&q), t, "H");
            assert_close(&a.bias(&q, &qd), &b.bias(&q, &qd), t, "B");
            assert_close(&a.gravity_torques(&q), &b.gravity_torques(&q), t, "g");
            let (ha, ba) = a.mass_matrix_and_bias(&q, &qd);
            assert_close(&ha, &b.mass_matrix(&q), t, "one-pass H");
            assert_close(&ba, &b.bias(&q, &qd), t, "one-pass B");
            assert_close(
                &a.forward_dynamics(&q, &qd, &tau).unwrap(),
                &b.forward_dynamics(&q, &qd, &tau).unwrap(),
                t,
                "θ̈",
            );
            let energy = |m: f64| SVector::<f64, 1>::new(m);
            assert_close(
                &energy(a.kinetic_energy(&q, &qd)),
                &energy(b.kinetic_energy(&q, &qd)),
                t,
                "T",
            );
            assert_close(
                &energy(a.potential_energy(&q)),
                &energy(b.potential_energy(&q)),
                t,
                "V",
            );
            assert_close(&a.center_of_mass(&q), &b.center_of_mass(&q), t, "COM");
            assert_close(
                &a.center_of_mass_jacobian(&q),
                &b.center_of_mass_jacobian(&q),
                t,
                "COM J",
            );
            assert_close(
                &a.centroidal_momentum_matrix(&q),
                &b.centroidal_momentum_matrix(&q),
                t,
                "A_G",
            );
            assert_close(
                &a.centroidal_momentum(&q, &qd),
                &b.centroidal_momentum(&q, &qd),
                t,
                "h_G",
            );
            for (ca, cb) in a.cog_positions(&q).iter().zip(b.cog_positions(&q).iter()) {
                assert_close(ca, cb, t, "COG positions");
            }
            for (ga, gb) in a.cog_jacobians(&q).iter().zip(b.cog_jacobians(&q).iter()) {
                assert_close(ga, gb, t, "G_i");
            }
            let (dqa, dqda) = a.inverse_dynamics_derivatives(&q, &qd, &qdd);
            let (dqb, dqdb) = b.inverse_dynamics_derivatives(&q, &qd, &qdd);
            assert_close(&dqa, &dqb, t, "∂τ/∂q");
            assert_close(&dqda, &dqdb, t, "∂τ/∂q̇");
            let (fa, fb) = (
                a.forward_dynamics_derivatives(&q, &qd, &tau).unwrap(),
                b.forward_dynamics_derivatives(&q, &qd, &tau).unwrap(),
            );
            assert_close(&fa.0, &fb.0, t, "∂q̈/∂q");
            assert_close(&fa.1, &fb.1, t, "∂q̈/∂q̇");
            assert_close(&fa.2, &fb.2, t, "H⁻¹");
            assert_close(
                &a.coriolis_matrix(&q, &qd),
                &b.coriolis_matrix(&q, &qd),
                t,
                "C",
            );
            assert_close(
                &a.gravity_torques_derivative(&q),
                &b.gravity_torques_derivative(&q),
                t,
                "∂g/∂q",
            );
            assert_close(
                &a.regressor(&q, &qd, &qdd),
                &b.regressor(&q, &qd, &qdd),
                t,
                "Y",
            );
            assert_close(
                &a.frame_jacobian_tcp(&q),
                &b.frame_jacobian_tcp(&q),
                t,
                "frame J",
            );
        }
    }};
}

#[test]
fn the_defaults_are_the_definitions_values() {
    let (rt, c) = (Tree4Runtime::new(), Tree4Const::new());
    // The field's defaults are the constant build's parameters, bit for bit.
    assert_eq!(rt.inertial_parameters(), c.inertial_parameters());
    assert_eq!(
        SVector::from(rt.inertial_parameters),
        rt.inertial_parameters()
    );
    assert_eq!(rt.check_inertial_parameters(), Ok(()));
    same_kernels!(rt, c, 1e-12);
}

#[test]
fn other_parameters_give_the_other_mechanism() {
    let other = Tree4Other::new();
    let mut rt = Tree4Runtime::new();
    rt.inertial_parameters = other.inertial_parameters().into();
    assert_eq!(rt.check_inertial_parameters(), Ok(()));
    assert_eq!(rt.inertial_parameters(), other.inertial_parameters());
    // They differ from the defaults everywhere it matters.
    let q = SVector::<f64, 4>::new(0.3, -0.4, 0.1, 0.7);
    let h0 = Tree4Runtime::new().mass_matrix(&q);
    assert!((rt.mass_matrix(&q) - h0).abs().max() > 0.01);
    same_kernels!(rt, other, 1e-12);
}

/// A random physical body: a box of random mass and sides at a random COG, turned by a random
/// rotation, as `[m, m·c, I about the origin]`.
fn random_body(rng: &mut Rng) -> [f64; 10] {
    let m = 0.2 + 2.0 * rng.next().abs();
    let sides: SVector<f64, 3> = rng.vector(0.4);
    let (a, b, c) = (sides[0], sides[1], sides[2]);
    let diag = SMatrix::<f64, 3, 3>::from_diagonal(&SVector::<f64, 3>::new(
        m * (b * b + c * c) / 12.0,
        m * (a * a + c * c) / 12.0,
        m * (a * a + b * b) / 12.0,
    ));
    let axis: SVector<f64, 3> = rng.vector(1.0);
    let r = cogdyn::nalgebra::Rotation3::new(axis).into_inner();
    let ic = r * diag * r.transpose();
    let cog: SVector<f64, 3> = rng.vector(0.2);
    let io =
        ic + (SMatrix::<f64, 3, 3>::identity() * cog.norm_squared() - cog * cog.transpose()) * m;
    [
        m,
        m * cog[0],
        m * cog[1],
        m * cog[2],
        io[(0, 0)],
        io[(0, 1)],
        io[(1, 1)],
        io[(0, 2)],
        io[(1, 2)],
        io[(2, 2)],
    ]
}

#[test]
fn without_derivatives_the_field_still_drives_the_kernels() {
    let other = Tree4Other::new();
    let mut lean = Tree4Lean::new();
    assert_eq!(lean.check_inertial_parameters(), Ok(()));
    lean.inertial_parameters = other.inertial_parameters().into();
    assert_eq!(lean.inertial_parameters(), other.inertial_parameters());
    let q = SVector::<f64, 4>::new(0.3, -0.4, 0.1, 0.7);
    let qd = SVector::<f64, 4>::new(-0.2, 0.5, 0.3, -1.0);
    assert_close(
        &lean.inverse_dynamics(&q, &qd, &qd),
        &other.inverse_dynamics(&q, &qd, &qd),
        1e-12,
        "τ",
    );
    assert_close(&lean.mass_matrix(&q), &other.mass_matrix(&q), 1e-12, "H");
}

#[test]
fn random_parameters_are_linear_through_the_regressor() {
    let mut rng = Rng(5);
    let mut rt = Tree4Runtime::new();
    let n_links = Tree4Runtime::<f64>::NUM_LINKS;
    for _ in 0..4 {
        for l in 0..n_links {
            rt.inertial_parameters[10 * l..10 * l + 10].copy_from_slice(&random_body(&mut rng));
        }
        assert_eq!(rt.check_inertial_parameters(), Ok(()));
        let pi = rt.inertial_parameters();
        for _ in 0..3 {
            let q: SVector<f64, 4> = rng.vector(1.5);
            let qd: SVector<f64, 4> = rng.vector(2.0);
            let qdd: SVector<f64, 4> = rng.vector(3.0);
            let tau = rt.inverse_dynamics(&q, &qd, &qdd);
            assert_close(&tau, &(rt.regressor(&q, &qd, &qdd) * pi), 1e-12, "τ = Y π");
            // H's columns from the regressor: τ(q, 0, e_j) − τ(q, 0, 0).
            let z = SVector::<f64, 4>::zeros();
            let g = rt.regressor(&q, &z, &z) * pi;
            let h = SMatrix::<f64, 4, 4>::from_fn(|r, c| {
                let e = SVector::<f64, 4>::from_fn(|k, _| f64::from(u8::from(k == c)));
                (rt.regressor(&q, &z, &e) * pi - g)[r]
            });
            let hm = rt.mass_matrix(&q);
            assert_close(&hm, &h, 1e-12, "H = columns of Y π");
            assert_close(&hm, &hm.transpose(), 0.0, "H symmetric");
            assert!(hm.cholesky().is_some(), "H positive definite");
            let t = SVector::<f64, 1>::new(rt.kinetic_energy(&q, &qd));
            assert_close(
                &t,
                &SVector::<f64, 1>::new(0.5 * qd.dot(&(hm * qd))),
                1e-12,
                "T = ½ q̇ᵀHq̇",
            );
            let acc = rt.forward_dynamics(&q, &qd, &tau).unwrap();
            assert_close(&acc, &qdd, 1e-9, "forward ∘ inverse");
        }
    }
}

#[test]
fn non_physical_parameters_are_reported() {
    let mut rt = Tree4Runtime::new();
    rt.inertial_parameters[20] = -0.4; // the slider's mass
    assert_eq!(
        rt.check_inertial_parameters(),
        Err(cogdyn::DynamicsError::NonPhysicalInertia { link: 2 })
    );
    rt.inertial_parameters[20] = f64::INFINITY;
    assert_eq!(
        rt.check_inertial_parameters(),
        Err(cogdyn::DynamicsError::NonFinite {
            argument: "inertial_parameters",
            index: 20
        })
    );
}

#[test]
fn runtime_parameters_in_f32() {
    let rt = Tree4Runtime::<f32>::default();
    let c = Tree4Const::new();
    let q = SVector::<f64, 4>::new(0.3, -0.4, 0.1, 0.7);
    let qd = SVector::<f64, 4>::new(-0.2, 0.5, 0.3, -1.0);
    let tau32 = rt.inverse_dynamics(&q.cast(), &qd.cast(), &qd.cast());
    let tau = c.inverse_dynamics(&q, &qd, &qd);
    assert_close(&tau32.cast::<f64>(), &tau, 1e-5, "f32 τ");
}

/// The spatial four-bar of `tests/spatial_loops.rs` (every axis along z, driven at D) with the
/// link lines given, or with that file's.
macro_rules! four_bar {
    ($(#[$attr:meta])* $name:ident) => {
        four_bar! {
            $(#[$attr])*
            $name {
                link crank   { mass: 0.628, inertia: [1.0e-4, 2.2e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
                link coupler { mass: 0.628, inertia: [2.0e-4, 2.3e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
                link rocker  { mass: 0.628, inertia: [3.0e-4, 2.4e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
            }
        }
    };
    ($(#[$attr:meta])* $name:ident { $($links:tt)* }) => {
        cog_mechanism! {
            $(#[$attr])*
            pub struct $name;
            spatial;
            gravity: [0.0, -9.81, 0.0];
            $($links)*
            joint A: revolute { parent: ground, child: crank, axis: [0.0, 0.0, 1.0] }
            joint B: revolute { parent: crank, child: coupler, xyz: [0.20, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
            joint D: revolute { parent: ground, child: rocker, xyz: [0.20, 0.0, 0.0], axis: [0.0, 0.0, 1.0], active }
            loop C: revolute {
                parent: coupler, child: rocker, xyz: [0.20, 0.0, 0.0], child_xyz: [0.20, 0.0, 0.0],
                axis: [0.0, 0.0, 1.0]
            }
        }
    };
}

four_bar! {
    /// The spatial four-bar of `tests/spatial_loops.rs`, its parameters a runtime field.
    #[cogdyn(inertial_parameters = runtime)]
    FourBarRuntime
}

four_bar! {
    /// The same four-bar with other constant mass properties (a heavy coupler, offset COGs).
    FourBarOther {
        link crank   { mass: 0.3, inertia: [1.0e-4, 1.2e-3, 1.1e-3], cog: [0.08, 0.01, 0.0] }
        link coupler { mass: 1.7, inertia: [4.0e-4, 5.3e-3, 5.1e-3], cog: [0.12, -0.02, 0.01] }
        link rocker  { mass: 0.5, inertia: [3.0e-4, 2.0e-3, 1.9e-3], cog: [0.06, 0.0, 0.0] }
    }
}

four_bar! {
    /// The runtime four-bar without derivatives: `inertial_parameters()` and the check remain.
    #[cogdyn(inertial_parameters = runtime, derivatives = false)]
    FourBarLean
}

#[test]
fn closed_loops_use_the_runtime_parameters() {
    use cogdyn::closed::{ClosedDerivatives, ClosedMechanism};
    use cogdyn::nalgebra::Vector1;
    let other = FourBarOther::new();
    let mut rt = FourBarRuntime::new();
    assert_eq!(rt.check_inertial_parameters(), Ok(()));
    rt.inertial_parameters = other.inertial_parameters().into();
    assert_eq!(rt.check_inertial_parameters(), Ok(()));
    let mut lean = FourBarLean::new();
    assert_eq!(lean.check_inertial_parameters(), Ok(()));
    lean.inertial_parameters = rt.inertial_parameters;
    assert_eq!(lean.inertial_parameters(), other.inertial_parameters());
    // A parallelogram laid flat is a dead centre: start both from the same open assembly.
    let mode = SVector::<f64, 3>::new(1.0, -1.0, 1.0);
    rt.assembly_mode = mode;
    let mut other = other;
    other.assembly_mode = mode;
    for k in 0..5 {
        let qa = Vector1::new(0.6 + 0.25 * f64::from(k));
        let q = rt.solve(&qa).unwrap().q;
        assert_close(&q, &other.solve(&qa).unwrap().q, 1e-12, "the same assembly");
        let (qda, qdda) = (Vector1::new(1.3 - 0.4 * f64::from(k)), Vector1::new(0.7));
        let tau = rt.inverse_dynamics_at(&q, &qda, &qdda).unwrap();
        assert_close(
            &tau,
            &other.inverse_dynamics_at(&q, &qda, &qdda).unwrap(),
            1e-12,
            "τ_a",
        );
        assert_close(
            &rt.mass_matrix_at(&q).unwrap(),
            &other.mass_matrix_at(&q).unwrap(),
            1e-12,
            "H_a",
        );
        assert_close(
            &rt.forward_dynamics_at(&q, &qda, &tau).unwrap(),
            &qdda,
            1e-9,
            "forward ∘ inverse",
        );
        assert_close(
            &lean.inverse_dynamics_at(&q, &qda, &qdda).unwrap(),
            &tau,
            1e-12,
            "τ_a without derivatives",
        );
        let (dq, dqd) = rt
            .generalized_forces_derivatives_at(&q, &qda, &qdda)
            .unwrap();
        let (oq, oqd) = other
            .generalized_forces_derivatives_at(&q, &qda, &qdda)
            .unwrap();
        assert_close(&dq, &oq, 1e-12, "∂Q/∂θa");
        assert_close(&dqd, &oqd, 1e-12, "∂Q/∂θ̇a");
        let y = rt.regressor_at(&q, &qda, &qdda).unwrap();
        assert_close(
            &(y * rt.inertial_parameters()),
            &rt.generalized_forces_at(&q, &qda, &qdda).unwrap(),
            1e-12,
            "Y_a π = generalized forces",
        );
    }
}

/// A floating base with a ball joint and a revolute joint below it, with the link lines given.
macro_rules! floating3 {
    ($(#[$attr:meta])* $name:ident { $($links:tt)* }) => {
        cog_mechanism! {
            $(#[$attr])*
            pub struct $name;
            spatial;
            gravity: [0.0, 0.0, -9.81];
            $($links)*
            joint root: free { child: torso }
            joint shoulder: spherical { parent: torso, child: arm, xyz: [0.1, 0.2, 0.3], rpy: [0.2, -0.1, 0.4] }
            joint elbow: revolute { parent: arm, child: hand, xyz: [0.0, 0.0, -0.25], axis: [0.0, 0.6, 0.8] }
        }
    };
}

floating3! {
    /// Runtime parameters on a floating base with a ball joint.
    #[cogdyn(inertial_parameters = runtime)]
    FloatingRuntime {
        link torso { mass: 3.0, inertia: [0.05, 0.002, -0.003, 0.06, 0.001, 0.04], cog: [0.02, -0.01, 0.05] }
        link arm { mass: 0.8, inertia: [0.004, 0.0003, 0.0001, 0.005, -0.0002, 0.002], cog: [0.0, 0.1, 0.02] }
        link hand { mass: 0.4, inertia: [0.001, 0.0002, 0.0, 0.0012, 0.0, 0.0009], cog: [0.03, 0.0, -0.05] }
    }
}

floating3! {
    /// The same tree with other constant mass properties.
    FloatingOther {
        link torso { mass: 4.5, inertia: [0.07, -0.004, 0.001, 0.05, 0.002, 0.06], cog: [-0.03, 0.02, 0.08] }
        link arm { mass: 1.1, inertia: [0.006, 0.0001, -0.0003, 0.004, 0.0002, 0.003], cog: [0.02, 0.12, -0.01] }
        link hand { mass: 0.25, inertia: [0.0008, 0.0, 0.0001, 0.0011, -0.0001, 0.0007], cog: [0.0, 0.02, -0.08] }
    }
}

/// The floating base and the ball joint go through the runtime field too: given the other
/// mechanism's parameters, every dynamics kernel, the tangent-space derivatives and the
/// spatial-algebra Coriolis matrix are that mechanism's.
#[test]
fn a_floating_base_uses_the_runtime_parameters() {
    let other = FloatingOther::new();
    let mut rt = FloatingRuntime::new();
    rt.inertial_parameters = other.inertial_parameters().into();
    assert_eq!(rt.check_inertial_parameters(), Ok(()));
    let mut rng = Rng(31);
    for _ in 0..4 {
        // Position, a unit base quaternion, a unit ball-joint quaternion, the elbow angle.
        let mut q = SVector::<f64, 12>::zeros();
        let p = rng.vector::<3>(1.0);
        let (u, w) = (
            rng.vector::<4>(1.0).normalize(),
            rng.vector::<4>(1.0).normalize(),
        );
        q.fixed_rows_mut::<3>(0).copy_from(&p);
        q.fixed_rows_mut::<4>(3).copy_from(&u);
        q.fixed_rows_mut::<4>(7).copy_from(&w);
        q[11] = rng.vector::<1>(3.0)[0];
        let (v, a) = (rng.vector::<10>(2.0), rng.vector::<10>(3.0));
        let h = other.mass_matrix(&q);
        assert!((rt.mass_matrix(&q) - FloatingRuntime::new().mass_matrix(&q)).amax() > 1e-2);
        assert_close(&rt.mass_matrix(&q), &h, 1e-12, "H");
        assert_close(&rt.bias(&q, &v), &other.bias(&q, &v), 1e-12, "B");
        assert_close(
            &rt.inverse_dynamics(&q, &v, &a),
            &other.inverse_dynamics(&q, &v, &a),
            1e-12,
            "τ",
        );
        assert_close(
            &rt.coriolis_matrix(&q, &v),
            &other.coriolis_matrix(&q, &v),
            1e-12,
            "C",
        );
        let (dq, dv) = rt.inverse_dynamics_derivatives(&q, &v, &a);
        let (eq, ev) = other.inverse_dynamics_derivatives(&q, &v, &a);
        assert_close(&dq, &eq, 1e-12, "∂τ/∂q");
        assert_close(&dv, &ev, 1e-12, "∂τ/∂v");
        assert_close(
            &rt.forward_dynamics(&q, &v, &a).unwrap(),
            &other.forward_dynamics(&q, &v, &a).unwrap(),
            1e-11,
            "forward dynamics",
        );
        let y = rt.regressor(&q, &v, &a);
        assert_close(
            &(y * rt.inertial_parameters()),
            &other.inverse_dynamics(&q, &v, &a),
            1e-12,
            "Y π",
        );
    }
}
