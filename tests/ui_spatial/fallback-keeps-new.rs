use cogdyn::cog_mechanism;

// One mistake in the definition: the placeholder struct keeps `new` and `Default`, so the
// only error is the definition's (no "no function or associated item named `new`").
cog_mechanism! {
    pub struct Arm;
    spatial;
    link upper { mass: -1.0, inertia: [0.1, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
}

fn main() {
    let _arm = Arm::new();
    let _single = Arm::<f32>::default();
}
