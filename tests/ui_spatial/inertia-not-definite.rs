use cogdyn::cog_mechanism;

// ixx = iyy = ixy: the principal moments are 0, 0.1 and 0.2.
cog_mechanism! {
    pub struct Arm;
    spatial;
    link upper { mass: 1.0, inertia: [0.1, 0.1, 0.0, 0.1, 0.0, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
}

fn main() {}
