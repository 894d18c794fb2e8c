use cogdyn::cog_mechanism;

cog_mechanism! {
    #[cogdyn(max_stements = 100)]
    pub struct Arm;
    link a { mass: 1.0, inertia: 0.01, cog: [0.1, 0.0] }
    joint j1: revolute { parent: ground, child: a, active }
}

cog_mechanism! {
    #[cogdyn(max_statements = 0)]
    pub struct Other;
    link a { mass: 1.0, inertia: 0.01, cog: [0.1, 0.0] }
    joint j1: revolute { parent: ground, child: a, active }
}

fn main() {}
