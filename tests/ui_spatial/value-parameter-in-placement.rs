use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    spatial;
    param l = 0.5;
    link upper { mass: 1.0, inertia: [0.1, 0.1, 0.1], cog: [l, 0.0, 0.0] }
    joint shoulder: revolute { parent: ground, child: upper, xyz: [l, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
}

fn main() {}
