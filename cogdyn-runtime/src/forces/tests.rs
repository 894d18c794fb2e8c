//! Virtual work of the force helpers, spring–damper energetics, friction, and the drive
//! wrapper's power balance.

use nalgebra::{SMatrix, Vector1, Vector2, Vector3, Vector6};
use std::println;

use super::*;
use crate::integrate::{State, rk4_step};
use crate::test_models::{Lcg, Pendulum, TwoLinkArm, allocations_in};

#[test]
fn generalized_forces_satisfy_virtual_work() {
    let mut rng = Lcg(7);
    for _ in 0..10 {
        let qd = rng.vector::<3>(2.0);
        let j2 = SMatrix::<f64, 2, 3>::from_fn(|_, _| rng.next());
        let f2: Vector2<f64> = rng.vector(5.0);
        assert!((planar_point_force(&j2, &f2).dot(&qd) - f2.dot(&(j2 * qd))).abs() < 1e-12);
        let j3 = SMatrix::<f64, 3, 3>::from_fn(|_, _| rng.next());
        let w3: Vector3<f64> = rng.vector(5.0);
        assert!((planar_wrench(&j3, &w3).dot(&qd) - w3.dot(&(j3 * qd))).abs() < 1e-12);
        assert!((spatial_point_force(&j3, &w3).dot(&qd) - w3.dot(&(j3 * qd))).abs() < 1e-12);
        let j6 = SMatrix::<f64, 6, 3>::from_fn(|_, _| rng.next());
        let w6: Vector6<f64> = rng.vector(5.0);
        assert!((spatial_wrench(&j6, &w6).dot(&qd) - w6.dot(&(j6 * qd))).abs() < 1e-12);
    }
}

/// A wrench on a body rotating about a fixed z axis through the origin: the generalized
/// force is the moment about the axis, `(p × f)_z + n_z`.
#[test]
fn spatial_wrench_on_a_revolute_body_is_the_axial_moment() {
    let (c, s, r) = (0.3f64.cos(), 0.3f64.sin(), 0.7);
    // Point p = r (c, s, 0.2); v = ω × p = θ̇ (−p_y, p_x, 0); ω = θ̇ z.
    let p = Vector3::new(r * c, r * s, 0.2);
    let j = SMatrix::<f64, 6, 1>::new(-p.y, p.x, 0.0, 0.0, 0.0, 1.0);
    let f = Vector3::new(1.0, -2.0, 3.0);
    let n = Vector3::new(0.5, 0.25, -0.4);
    let w = Vector6::new(f.x, f.y, f.z, n.x, n.y, n.z);
    let q = spatial_wrench(&j, &w)[0];
    assert!((q - (p.cross(&f).z + n.z)).abs() < 1e-15);
}

/// The elastic part of a spring from the arm's tip to a ground anchor is `−∂V_s/∂θ`.
#[test]
fn spring_to_ground_is_the_gradient_of_its_energy() {
    let arm = TwoLinkArm::<f64>::new();
    let spring = SpringDamper::new(40.0, 0.0, 0.3);
    let anchor = Vector2::new(0.4, -1.2);
    let v = |q: &Vector2<f64>| spring.potential_energy(&arm.tip(q).0, &anchor);
    let mut rng = Lcg(11);
    for _ in 0..10 {
        let q = rng.vector::<2>(3.0);
        let qd = rng.vector::<2>(2.0);
        let (p, j) = arm.tip(&q);
        let gq = spring.to_ground(&PointMotion::new(p, j, &qd), &anchor);
        let e = 1e-6;
        let grad = Vector2::from_fn(|k, _| {
            let (mut a, mut b) = (q, q);
            a[k] += e;
            b[k] -= e;
            (v(&a) - v(&b)) / (2.0 * e)
        });
        assert!((gq + grad).abs().max() < 1e-6, "{gq} vs {grad}");
    }
}

/// Between two points of the mechanism: `Q·θ̇ = −dV_s/dt − c L̇²`, and zero when they
/// coincide.
#[test]
fn spring_between_links_power_and_degenerate_case() {
    let arm = TwoLinkArm::<f64>::new();
    let spring = SpringDamper::new(25.0, 3.0, 0.2);
    let mut rng = Lcg(12);
    for _ in 0..10 {
        let q = rng.vector::<2>(3.0);
        let qd = rng.vector::<2>(2.0);
        let (pa, ja) = arm.cog1(&q);
        let (pb, jb) = arm.tip(&q);
        let a = PointMotion::new(pa, ja, &qd);
        let b = PointMotion::new(pb, jb, &qd);
        let power = spring.between(&a, &b).dot(&qd);
        let vs = |q: &Vector2<f64>| spring.potential_energy(&arm.cog1(q).0, &arm.tip(q).0);
        let e = 1e-6;
        let dvdt = (vs(&(q + qd * e)) - vs(&(q - qd * e))) / (2.0 * e);
        let d = b.position - a.position;
        let rate = d.normalize().dot(&(b.velocity - a.velocity));
        assert!((power - (-dvdt - 3.0 * rate * rate)).abs() < 1e-6);
        // Action and reaction: the force on b is minus the force on a.
        let fa = spring.force_on_a(&a.position, &a.velocity, &b.position, &b.velocity);
        let fb = spring.force_on_a(&b.position, &b.velocity, &a.position, &a.velocity);
        assert!((fa + fb).abs().max() < 1e-12);
    }
    let p = PointMotion::<f64, 3, 2>::new(
        Vector3::new(1.0, 2.0, 3.0),
        SMatrix::zeros(),
        &Vector2::new(1.0, 1.0),
    );
    assert_eq!(spring.between(&p, &p), Vector2::zeros());
    assert_eq!(spring.tension(0.5, -0.1), 25.0 * 0.3 - 0.3);
}

#[test]
fn friction_is_smooth_odd_and_dissipative() {
    let f = JointFriction::new(0.2, 1.5, 0.01);
    assert_eq!(f.torque(0.0), 0.0);
    assert!((f.torque(1.0) - (0.2 + 1.5 * 100f64.tanh())).abs() < 1e-15);
    assert_eq!(f.torque(-0.3), -f.torque(0.3));
    // Within 0.5% of the Coulomb level at 3 v_s; linear ramp τ_c/v_s near zero.
    assert!(1.5 * 3f64.tanh() > 0.995 * 1.5);
    assert!((f.torque(1e-6) / 1e-6 - (0.2 + 1.5 / 0.01)).abs() < 1e-3);
    let mut rng = Lcg(5);
    for _ in 0..100 {
        let w = rng.next() * 3.0;
        assert!(f.torque(w) * w >= 0.0);
    }
    let ideal = JointFriction::new(0.0, 2.0, 0.0);
    assert_eq!(
        [ideal.torque(-1e-9), ideal.torque(0.0), ideal.torque(1e-9)],
        [-2.0, 0.0, 2.0]
    );
    assert_eq!(JointFriction::<f64>::none().torque(3.0), 0.0);
    let all = joint_friction_torques(&[f, ideal], &Vector2::new(0.5, -0.5));
    assert_eq!(all, Vector2::new(f.torque(0.5), -2.0));
}

fn arm_with_drives() -> WithDrives<TwoLinkArm<f64>, f64, 2> {
    WithDrives::new(
        TwoLinkArm::new(),
        [
            JointDrive::new(50.0, 2e-5, JointFriction::new(0.3, 0.8, 0.05)),
            JointDrive::new(-30.0, 1.5e-5, JointFriction::new(0.1, 0.4, 0.05)),
        ],
    )
}

#[test]
fn drives_add_reflected_inertia_and_friction() {
    let d = arm_with_drives();
    let (q, qd, qdd) = (
        Vector2::new(0.3, -0.2),
        Vector2::new(1.0, -2.0),
        Vector2::new(0.5, 0.7),
    );
    let arm = d.mechanism;
    let dh = d.mass_matrix(&q) - arm.mass_matrix(&q);
    let reflected = SMatrix::from_diagonal(&Vector2::new(0.05, 0.0135));
    assert!((dh - reflected).abs().max() < 1e-15, "{dh}");
    assert!((d.reflected_inertia() - dh.diagonal()).abs().max() < 1e-15);
    let fric = Vector2::new(
        d.drives[0].friction.torque(1.0),
        d.drives[1].friction.torque(-2.0),
    );
    assert_eq!(d.friction_torques(&qd), fric);
    assert!((d.bias(&q, &qd) - arm.bias(&q, &qd) - fric).abs().max() < 1e-12);
    assert_eq!(d.gravity_torques(&q), arm.gravity_torques(&q));
    let tau = d.inverse_dynamics(&q, &qd, &qdd);
    assert!(
        (tau - (d.mass_matrix(&q) * qdd + d.bias(&q, &qd)))
            .abs()
            .max()
            < 1e-12
    );
    assert!(
        (d.forward_dynamics(&q, &qd, &tau).unwrap() - qdd)
            .abs()
            .max()
            < 1e-10
    );
    let rotor = 0.5 * (0.05 * 1.0 + 0.0135 * 4.0);
    assert!((d.kinetic_energy(&q, &qd) - arm.kinetic_energy(&q, &qd) - rotor).abs() < 1e-12);
    assert_eq!(d.potential_energy(&q), arm.potential_energy(&q));
    // τ = r τ_motor, both ways, and motor speed r θ̇.
    let motor = d.motor_torques(&tau);
    assert_eq!(motor, Vector2::new(tau[0] / 50.0, tau[1] / -30.0));
    assert!((d.joint_torques(&motor) - tau).abs().max() < 1e-12);
    assert_eq!(d.motor_velocities(&qd), Vector2::new(50.0, 60.0));
    assert_eq!(
        <WithDrives<TwoLinkArm<f64>, f64, 2> as Mechanism<f64, 2>>::JOINT_NAMES,
        ["shoulder", "elbow"]
    );
    let ideal = WithDrives::new(arm, [JointDrive::ideal(); 2]);
    assert_eq!(ideal.mass_matrix(&q), arm.mass_matrix(&q));
    assert_eq!(ideal.bias(&q, &qd), arm.bias(&q, &qd));
}

/// `τ · θ̇ = dE/dt + τ_f · θ̇` at random states, with `dE/dt` by central differences along the
/// motion `(θ̇, θ̈)` that forward dynamics gives.
#[test]
fn drives_power_balance() {
    let d = arm_with_drives();
    let mut rng = Lcg(99);
    let mut worst = 0.0f64;
    for _ in 0..50 {
        let q = rng.vector::<2>(3.0);
        let qd = rng.vector::<2>(3.0);
        let tau = rng.vector::<2>(10.0);
        let qdd = d.forward_dynamics(&q, &qd, &tau).unwrap();
        let e = 1e-5;
        let de_dt = (d.energy(&(q + qd * e), &(qd + qdd * e))
            - d.energy(&(q - qd * e), &(qd - qdd * e)))
            / (2.0 * e);
        let residual = tau.dot(&qd) - de_dt - d.friction_power(&qd);
        worst = worst.max(residual.abs() / tau.dot(&qd).abs().max(1.0));
        assert!(d.friction_power(&qd) >= 0.0);
    }
    println!("drives power balance: worst relative residual {worst:.2e}");
    assert!(worst < 1e-6, "{worst}");
}

/// Integrated power balance: over a driven, damped motion, `∫ τ·θ̇ dt = ΔE + ∫ τ_f·θ̇ dt`
/// (integrals by the trapezoidal rule on a 0.1 ms grid with RK4).
#[test]
fn drives_integrated_energy_budget() {
    let d = WithDrives::new(
        Pendulum::new(),
        [JointDrive::new(
            10.0,
            1e-4,
            JointFriction::new(0.05, 0.2, 0.02),
        )],
    );
    let control =
        |t: f64, _q: &Vector1<f64>, _qd: &Vector1<f64>| Vector1::new(2.0 * (3.0 * t).sin());
    let mut s = State::new(0.0, Vector1::new(-1.0), Vector1::new(0.0));
    let e0 = d.energy(&s.q, &s.qd);
    let h = 1e-4;
    let (mut work, mut lost) = (0.0, 0.0);
    let power = |s: &State<f64, 1>| {
        (
            control(s.t, &s.q, &s.qd).dot(&s.qd),
            d.friction_power(&s.qd),
        )
    };
    for _ in 0..20_000 {
        let (w0, l0) = power(&s);
        s = rk4_step(&d, control, &s, h).unwrap();
        let (w1, l1) = power(&s);
        work += 0.5 * h * (w0 + w1);
        lost += 0.5 * h * (l0 + l1);
    }
    let de = d.energy(&s.q, &s.qd) - e0;
    println!(
        "drives energy budget over 2 s: work {work:.6} J = ΔE {de:.6} J + friction {lost:.6} J \
         (residual {:.1e} J)",
        work - de - lost
    );
    assert!(lost > 0.01);
    assert!((work - de - lost).abs() < 1e-6, "{}", work - de - lost);
}

#[test]
fn force_helpers_do_not_allocate() {
    let arm = TwoLinkArm::<f64>::new();
    let d = arm_with_drives();
    let (q, qd) = (Vector2::new(0.3, -0.2), Vector2::new(1.0, -2.0));
    let (n, ()) = allocations_in(|| {
        let (p, j) = arm.tip(&q);
        let a = PointMotion::new(p, j, &qd);
        SpringDamper::new(1.0, 0.1, 0.2).to_ground(&a, &Vector2::zeros());
        planar_point_force(&j, &Vector2::new(1.0, 2.0));
        d.forward_dynamics(&q, &qd, &Vector2::new(1.0, 1.0))
            .unwrap();
        d.inverse_dynamics(&q, &qd, &qd);
    });
    assert_eq!(n, 0);
}

/// The elements' forces are minus the gradients of their potentials (central differences) at
/// rest, and the damping acts against the motion.
#[test]
fn element_forces_are_the_gradients_of_their_potentials() {
    let arm = TwoLinkArm::<f64>::new();
    let tip = |q: &SVector<f64, 2>| arm.tip(q);
    let cog1 = |q: &SVector<f64, 2>| arm.cog1(q);
    let elements = (
        PointSpring::new(
            SpringDamper::new(30.0, 0.0, 0.05),
            Vector2::new(0.3, -0.1),
            tip,
        ),
        PointSpring::new(SpringDamper::new(12.0, 0.0, 0.02), cog1, tip),
        JointSpring {
            joint: 1,
            stiffness: 0.7,
            damping: 0.0,
            rest: 0.2,
        },
    );
    let mut rng = Lcg(11);
    for _ in 0..5 {
        let q: Vector2<f64> = rng.vector(1.5);
        let f = elements.force(&q, &Vector2::zeros());
        let h = 1e-6;
        for k in 0..2 {
            let mut dq = Vector2::zeros();
            dq[k] = h;
            let grad = (elements.potential(&(q + dq)) - elements.potential(&(q - dq))) / (2.0 * h);
            assert!(
                (f[k] + grad).abs() <= 1e-7 * (1.0 + grad.abs()),
                "{k}: {} vs {}",
                f[k],
                -grad
            );
        }
    }
    let damped = JointSpring {
        joint: 0,
        stiffness: 0.0,
        damping: 0.5,
        rest: 0.0,
    };
    let qd = Vector2::new(2.0, -1.0);
    assert!(Element::<f64, 2>::force(&damped, &Vector2::zeros(), &qd).dot(&qd) < 0.0);
    assert_eq!(Element::<f64, 2>::force(&(), &qd, &qd), Vector2::zeros());
}

/// A tree with springs: inverse(forward) round-trips, and a free swing conserves `T + V + V_e`.
#[test]
fn with_forces_conserves_energy_and_round_trips() {
    let arm = TwoLinkArm::<f64>::new();
    let tip = |q: &SVector<f64, 2>| arm.tip(q);
    let sprung = WithForces::new(
        arm,
        [
            PointSpring::new(
                SpringDamper::new(20.0, 0.0, 0.1),
                Vector2::new(0.2, 0.2),
                tip,
            ),
            PointSpring::new(
                SpringDamper::new(5.0, 0.0, 0.0),
                Vector2::new(-0.1, 0.0),
                tip,
            ),
        ],
    );
    let (q, qd, qdd) = (
        Vector2::new(0.3, -0.4),
        Vector2::new(1.0, 0.5),
        Vector2::new(-2.0, 3.0),
    );
    let tau = sprung.inverse_dynamics(&q, &qd, &qdd);
    let back = sprung.forward_dynamics(&q, &qd, &tau).unwrap();
    assert!((back - qdd).amax() < 1e-10);
    // The elements changed the dynamics: the bare arm needs other torques.
    assert!((arm.inverse_dynamics(&q, &qd, &qdd) - tau).amax() > 1e-3);
    let mut s = State::new(0.0, Vector2::new(0.8, -0.3), Vector2::zeros());
    let e0 = sprung.energy(&s.q, &s.qd);
    let mut drift = 0.0f64;
    let zero = |_t: f64, _q: &Vector2<f64>, _qd: &Vector2<f64>| Vector2::zeros();
    for _ in 0..2000 {
        s = rk4_step(&sprung, zero, &s, 5e-4).unwrap();
        drift = drift.max((sprung.energy(&s.q, &s.qd) - e0).abs());
    }
    println!(
        "two-link arm with two point springs, 1 s RK4 0.5 ms: |ΔE| ≤ {drift:.2e} J of {e0:.4} J"
    );
    assert!(drift <= 1e-8 * (1.0 + e0.abs()), "{drift}");
    assert!((s.q[0] - 0.8).abs() > 0.05, "it moved");
}

/// A force callback that fails ends the integration with its error, at the step where it
/// fails; before that it acts like any element.
#[test]
fn a_failing_force_callback_ends_the_integration() {
    let arm = TwoLinkArm::<f64>::new();
    // A torsional spring on joint 0, and "the tool broke" once joint 0 passes 0.5 rad.
    let limit = ForceFn(|q: &Vector2<f64>, _qd: &Vector2<f64>| {
        if q[0] > 0.5 {
            Err(DynamicsError::SingularConstraint)
        } else {
            Ok(Vector2::new(-2.0 * q[0], 0.0))
        }
    });
    let spring = JointSpring {
        joint: 0,
        stiffness: 2.0,
        damping: 0.0,
        rest: 0.0,
    };
    let a = WithForces::new(arm, limit);
    let b = WithForces::new(arm, spring);
    let (q, qd) = (Vector2::new(0.2, 0.1), Vector2::new(0.3, 0.0));
    assert_eq!(
        a.forward_dynamics(&q, &qd, &Vector2::zeros()),
        b.forward_dynamics(&q, &qd, &Vector2::zeros())
    );
    let zero = |_t: f64, _q: &Vector2<f64>, _qd: &Vector2<f64>| Vector2::zeros();
    let push = |_t: f64, _q: &Vector2<f64>, _qd: &Vector2<f64>| Vector2::new(50.0, 0.0);
    let mut s = State::new(0.0, q, qd);
    let mut failed = None;
    for k in 0..2000 {
        match rk4_step(&a, push, &s, 1e-3) {
            Ok(next) => s = next,
            Err(e) => {
                failed = Some((k, e));
                break;
            }
        }
    }
    let (k, e) = failed.expect("the limit is reached");
    assert_eq!(e, DynamicsError::SingularConstraint);
    assert!(
        k > 0 && s.q[0] <= 0.5 + 1e-3,
        "stopped at step {k}, θ0 = {}",
        s.q[0]
    );
    assert!(rk4_step(&b, zero, &s, 1e-3).is_ok());
    // The infallible path sees NaN, not a wrong number.
    assert!(a.inverse_dynamics(&Vector2::new(0.6, 0.0), &qd, &qd)[0].is_nan());
    // The checked one reports the element's error; an out-of-range joint spring is an error.
    assert_eq!(
        a.inverse_dynamics_checked(&Vector2::new(0.6, 0.0), &qd, &qd),
        Err(DynamicsError::SingularConstraint)
    );
    let stray = WithForces::new(
        arm,
        JointSpring {
            joint: 2,
            stiffness: 1.0,
            damping: 0.0,
            rest: 0.0,
        },
    );
    assert!(matches!(
        stray.forward_dynamics(&q, &qd, &Vector2::zeros()),
        Err(DynamicsError::NonFinite {
            argument: "applied",
            index: 2
        })
    ));
}

/// Joint friction as an element on a free two-link arm: `dE/dt = Q · θ̇ = −Σ τ_f,j θ̇_j ≤ 0`
/// (central differences of the energy along the motion that forward dynamics gives), the same
/// forward dynamics as the friction handed in as a torque, and an out-of-range index is an
/// error.
#[test]
fn friction_element_dissipates_its_power() {
    let arm = TwoLinkArm::new();
    let law = JointFriction::new(0.05, 0.3, 0.02);
    let rubbing = WithForces::new(arm, (Friction::at(0, law), Friction::at(1, law)));
    let mut rng = Lcg(17);
    let mut worst = 0.0f64;
    for _ in 0..50 {
        let q = rng.vector::<2>(3.0);
        let qd = rng.vector::<2>(3.0);
        let qdd = rubbing
            .forward_dynamics(&q, &qd, &Vector2::zeros())
            .unwrap();
        let h = 1e-5;
        let de_dt = (rubbing.energy(&(q + qd * h), &(qd + qdd * h))
            - rubbing.energy(&(q - qd * h), &(qd - qdd * h)))
            / (2.0 * h);
        let lost = law.torque(qd[0]) * qd[0] + law.torque(qd[1]) * qd[1];
        assert!(lost >= 0.0);
        worst = worst.max((de_dt + lost).abs() / lost.max(1.0));
        let friction = Vector2::new(law.torque(qd[0]), law.torque(qd[1]));
        let as_torque = arm.forward_dynamics(&q, &qd, &(-friction)).unwrap();
        assert!((qdd - as_torque).amax() <= 1e-12 * (1.0 + qdd.amax()));
    }
    println!("friction element: worst |dE/dt + τ_f·θ̇| {worst:.2e}");
    assert!(worst < 1e-6, "{worst}");
    let stray = WithForces::new(arm, Friction::at(2, law));
    assert_eq!(
        stray.forward_dynamics(
            &Vector2::zeros(),
            &Vector2::new(1.0, 0.0),
            &Vector2::zeros()
        ),
        Err(DynamicsError::NonFinite {
            argument: "applied",
            index: 2
        })
    );
}
