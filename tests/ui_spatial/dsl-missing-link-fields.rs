use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    spatial;
    link upper { inertia: [0.1, 0.1, 0.1] }
    link lower { mass: 1.0 }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
    joint elbow: revolute { parent: upper, child: lower, axis: [0.0, 1.0, 0.0] }
}

fn main() {}
