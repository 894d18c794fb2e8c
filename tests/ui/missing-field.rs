use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    link link1 { mass: 1.0, cog: [0.5, 0.0] }
    joint shoulder: revolute { child: link1 }
}

fn main() {}
