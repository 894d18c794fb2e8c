use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    gravity: [0.0, -9.81, 0.0];
    link upper { mass: 1.0, inertia: 0.1, cog: [0.5] }
    joint shoulder: revolute { parent: ground, child: upper }
}

fn main() {}
