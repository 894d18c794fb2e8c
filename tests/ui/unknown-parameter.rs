use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    param g = 9.81;
    param m = 1.0;
    gravity: [0.0, -g];
    link upper { mass: m3, inertia: 0.1, cog: [0.5, 0.0] }
    joint shoulder: revolute { parent: ground, child: upper }
}

fn main() {}
