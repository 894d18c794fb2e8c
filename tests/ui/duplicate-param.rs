use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    param m = 1.0;
    param m = 2.0;
    link upper { mass: m, inertia: 0.1, cog: [0.5, 0.0] }
    joint shoulder: revolute { parent: ground, child: upper }
}

fn main() {}
