use cogdyn::cog_mechanism;

cog_mechanism! {
    #[cogdyn(derivatives = 0)]
    pub struct Arm;
    link upper { mass: 1.0, inertia: 0.1, cog: [0.1, 0.0] }
    joint shoulder: revolute { parent: ground, child: upper, at: [0.0, 0.0] }
}

cog_mechanism! {
    /// Without derivatives, the methods are absent.
    #[cogdyn(derivatives = false)]
    pub struct Lean;
    link upper { mass: 1.0, inertia: 0.1, cog: [0.1, 0.0] }
    joint shoulder: revolute { parent: ground, child: upper, at: [0.0, 0.0] }
}

fn main() {
    let q = cogdyn::nalgebra::SVector::<f64, 1>::zeros();
    let _ = Lean::new().inverse_dynamics_derivatives(&q, &q, &q);
}
