use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Locked;
    link arm { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] }
    joint shoulder: revolute { parent: ground, child: arm, follows: PI / 2 }
}

fn main() {}
