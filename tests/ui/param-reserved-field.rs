use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    param loop_options = 1.0;
    link link1 { mass: loop_options, inertia: 0.01, cog: [0.1, 0.0] }
    joint j1: revolute { parent: ground, child: link1, active }
}

fn main() {}
