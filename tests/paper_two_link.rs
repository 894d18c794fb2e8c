//! The paper's two-link arm (Fig. 4(a)) against the paper's own closed forms, eqs. (23)–(35),
//! with the dot eq. (33) drops restored (`K12 = −l_G2 (θ̇1 + θ̇2) cos(θ1 + θ2)`), and against the
//! textbook two-link `H` and `B` from the Lagrangian.

use cogdyn::cog_mechanism;
use cogdyn::nalgebra::{Matrix2, Matrix3x2, Vector2};

const L1: f64 = 0.10;
const LG1: f64 = 0.05;
const LG2: f64 = 0.05;
const M: f64 = 1.54e-2;
const I: f64 = 1.29e-5;

cog_mechanism! {
    /// Fig. 4(a), with gravity as a runtime parameter.
    pub struct Arm;
    param g = 0.0;
    gravity: [0.0, -g];
    link link1 { mass: 1.54e-2, inertia: 1.29e-5, cog: [0.05, 0.0] }
    link link2 { mass: 1.54e-2, inertia: 1.29e-5, cog: [0.05, 0.0] }
    joint th1: revolute { parent: ground, child: link1, at: [0.0, 0.0], active }
    joint th2: revolute { parent: link1, child: link2, at: [0.10, 0.0], active }
}

/// Seeded xorshift: reproducible random states without a dependency.
struct Rng(u64);
impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
    fn vec2(&mut self, r: f64) -> Vector2<f64> {
        Vector2::new(self.uniform(-r, r), self.uniform(-r, r))
    }
}

fn close(a: f64, b: f64, scale: f64) -> bool {
    (a - b).abs() <= 1e-13 * scale.max(1.0) + 1e-12 * b.abs()
}

fn assert_mat_close<const R: usize, const C: usize>(
    what: &str,
    got: &cogdyn::nalgebra::SMatrix<f64, R, C>,
    want: &cogdyn::nalgebra::SMatrix<f64, R, C>,
) {
    let scale = want.amax();
    for r in 0..R {
        for c in 0..C {
            assert!(
                close(got[(r, c)], want[(r, c)], scale),
                "{what}[{r},{c}]: generated {} vs closed form {}",
                got[(r, c)],
                want[(r, c)]
            );
        }
    }
}

/// Eqs. (26), (27): G1 and G2.
fn paper_g(q: &Vector2<f64>) -> (Matrix3x2<f64>, Matrix3x2<f64>) {
    let (t1, t12) = (q[0], q[0] + q[1]);
    let g1 = Matrix3x2::new(-LG1 * t1.sin(), 0.0, LG1 * t1.cos(), 0.0, 1.0, 0.0);
    let g2 = Matrix3x2::new(
        -LG2 * t12.sin() - L1 * t1.sin(),
        -LG2 * t12.sin(),
        LG2 * t12.cos() + L1 * t1.cos(),
        LG2 * t12.cos(),
        1.0,
        1.0,
    );
    (g1, g2)
}

/// Eqs. (30)–(35): Ġ1 and Ġ2 = [K11 K12; K21 K22; 0 0], K12 with its dot restored.
fn paper_g_dot(q: &Vector2<f64>, qd: &Vector2<f64>) -> (Matrix3x2<f64>, Matrix3x2<f64>) {
    let (t1, t12) = (q[0], q[0] + q[1]);
    let (w1, w12) = (qd[0], qd[0] + qd[1]);
    let g1d = Matrix3x2::new(
        -LG1 * w1 * t1.cos(),
        0.0,
        -LG1 * w1 * t1.sin(),
        0.0,
        0.0,
        0.0,
    );
    let k11 = -LG2 * w12 * t12.cos() - w1 * L1 * t1.cos();
    let k12 = -LG2 * w12 * t12.cos();
    let k21 = -LG2 * w12 * t12.sin() - w1 * L1 * t1.sin();
    let k22 = -LG2 * w12 * t12.sin();
    let g2d = Matrix3x2::new(k11, k12, k21, k22, 0.0, 0.0);
    (g1d, g2d)
}

/// Textbook two-link arm from the Lagrangian (e.g. Spong's form), gravity `g` along −y.
fn textbook(q: &Vector2<f64>, qd: &Vector2<f64>, g: f64) -> (Matrix2<f64>, Vector2<f64>) {
    let (c2, s2) = (q[1].cos(), q[1].sin());
    let h11 = I + I + M * LG1 * LG1 + M * (L1 * L1 + LG2 * LG2 + 2.0 * L1 * LG2 * c2);
    let h12 = I + M * (LG2 * LG2 + L1 * LG2 * c2);
    let h22 = I + M * LG2 * LG2;
    let h = M * L1 * LG2 * s2;
    let coriolis = Vector2::new(
        -h * qd[1] * qd[1] - 2.0 * h * qd[0] * qd[1],
        h * qd[0] * qd[0],
    );
    let grav = Vector2::new(
        (M * LG1 + M * L1) * g * q[0].cos() + M * LG2 * g * (q[0] + q[1]).cos(),
        M * LG2 * g * (q[0] + q[1]).cos(),
    );
    (Matrix2::new(h11, h12, h12, h22), coriolis + grav)
}

#[test]
fn cog_jacobians_match_eqs_26_27() {
    let arm = Arm::new();
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    for _ in 0..200 {
        let q = rng.vec2(std::f64::consts::PI);
        let (g1, g2) = paper_g(&q);
        let [gen1, gen2] = arm.cog_jacobians(&q);
        assert_mat_close("G1", &gen1, &g1);
        assert_mat_close("G2", &gen2, &g2);
        assert_mat_close("G1 (per-link fn)", &arm.cog_jacobian_link1(&q), &g1);
        let stacked = arm.cog_jacobian(&q);
        assert_mat_close("G[3..6]", &stacked.fixed_rows::<3>(3).into_owned(), &g2);
    }
}

#[test]
fn cog_jacobian_dots_match_eqs_30_35() {
    let arm = Arm::new();
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for _ in 0..200 {
        let (q, qd) = (rng.vec2(std::f64::consts::PI), rng.vec2(5.0));
        let (g1d, g2d) = paper_g_dot(&q, &qd);
        let [gen1, gen2] = arm.cog_jacobian_dots(&q, &qd);
        assert_mat_close("Ġ1", &gen1, &g1d);
        assert_mat_close("Ġ2", &gen2, &g2d);
    }
}

#[test]
fn cog_poses_match_eqs_23_24() {
    let arm = Arm::new();
    let mut rng = Rng(77);
    for _ in 0..100 {
        let q = rng.vec2(std::f64::consts::PI);
        let [p1, p2] = arm.cog_poses(&q);
        let (t1, t12) = (q[0], q[0] + q[1]);
        let want1 = [LG1 * t1.cos(), LG1 * t1.sin(), t1];
        let want2 = [
            L1 * t1.cos() + LG2 * t12.cos(),
            L1 * t1.sin() + LG2 * t12.sin(),
            t12,
        ];
        for r in 0..3 {
            assert!(close(p1[r], want1[r], 1.0), "q1[{r}]");
            assert!(close(p2[r], want2[r], 1.0), "q2[{r}]");
        }
    }
}

#[test]
fn mass_matrix_and_bias_match_textbook_closed_form() {
    let mut rng = Rng(12345);
    for g in [0.0, 9.81] {
        let arm = Arm { g };
        for _ in 0..200 {
            let (q, qd) = (rng.vec2(std::f64::consts::PI), rng.vec2(5.0));
            let (h, b) = textbook(&q, &qd, g);
            assert_mat_close("H", &arm.mass_matrix(&q), &h);
            assert_mat_close("B", &arm.bias(&q, &qd), &b);
            let grav = textbook(&q, &Vector2::zeros(), g).1;
            assert_mat_close("Gᵀb", &arm.gravity_torques(&q), &grav);
            let qdd = rng.vec2(10.0);
            assert_mat_close("τ", &arm.inverse_dynamics(&q, &qd, &qdd), &(h * qdd + b));
            let e_kin = 0.5 * qd.dot(&(h * qd));
            assert!(close(arm.kinetic_energy(&q, &qd), e_kin, 1e-6), "T");
        }
    }
}

/// The same kernels in `f32` (a microcontroller's scalar) agree with `f64` to f32 precision.
#[test]
fn f32_gives_the_same_torques() {
    let arm64 = Arm { g: 9.81 };
    let arm32 = Arm::<f32> { g: 9.81 };
    let mut rng = Rng(4242);
    for _ in 0..50 {
        let (q, qd, qdd) = (rng.vec2(3.0), rng.vec2(3.0), rng.vec2(3.0));
        let t64 = arm64.inverse_dynamics(&q, &qd, &qdd);
        let t32 = arm32.inverse_dynamics(&q.cast(), &qd.cast(), &qdd.cast());
        for k in 0..2 {
            // f32 has a 2^-24 relative epsilon; torques here are O(1e-3) N m.
            assert!(
                (t32[k] as f64 - t64[k]).abs() <= 1e-5 * t64.amax().max(1e-3),
                "τ{k}: f32 {} vs f64 {}",
                t32[k],
                t64[k]
            );
        }
    }
}
