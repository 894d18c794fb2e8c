use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    spatial;
    param m = 1.0;
    param m2 = 2.0 * m;
    link upper { mass: m, inertia: [0.1, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
}

fn main() {}
