use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    spatial;
    param PI = 3.0;
    param loop_options = 1.0;
    link upper { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
}

fn main() {}
