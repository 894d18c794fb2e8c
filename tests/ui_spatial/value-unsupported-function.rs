use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    spatial;
    link upper { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, rpy: [(sin)(0.5), 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
}

fn main() {}
