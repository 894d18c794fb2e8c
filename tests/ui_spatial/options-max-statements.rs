use cogdyn::cog_mechanism;

cog_mechanism! {
    #[cogdyn(max_statements = 0)]
    pub struct Arm;
    spatial;
    link upper { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
}

cog_mechanism! {
    #[cogdyn(max_statements = "many")]
    pub struct Other;
    spatial;
    link upper { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
}

fn main() {}
