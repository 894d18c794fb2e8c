use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    link upper { mas: 1.0, mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] }
    joint shoulder: revolute { parent: ground, child: upper, actuated }
}

fn main() {}
