use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    spatial;
    param length = 0.5;
    param m = 1.0;
    link upper { mass: zz, inertia: [0.1, 0.1, 0.1], cog: [lenght, 0.0, 0.0] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
}

fn main() {}
