use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    param l = 0.0;
    link upper { mass: 1.0, inertia: 0.1, cog: [1.0 / l, 0.0] }
    joint shoulder: revolute { parent: ground, child: upper }
}

fn main() {}
