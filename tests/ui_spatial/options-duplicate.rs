use cogdyn::cog_mechanism;

cog_mechanism! {
    #[cogdyn(max_statements = 100, max_statements = 200)]
    pub struct Arm;
    spatial;
    link upper { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
}

fn main() {}
