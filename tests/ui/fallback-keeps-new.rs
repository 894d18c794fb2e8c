use cogdyn::cog_mechanism;

// One mistake in the definition: the placeholder struct keeps `new` and `Default`, so the
// only error is the definition's (no "no function or associated item named `new`").
cog_mechanism! {
    pub struct Arm;
    link upper { mass: -1.0, inertia: 0.1, cog: [0.5, 0.0] }
    joint shoulder: revolute { parent: ground, child: upper }
}

fn main() {
    let _arm = Arm::new();
    let _single = Arm::<f32>::default();
}
