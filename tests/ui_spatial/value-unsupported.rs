use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    spatial;
    link upper { mass: 1 as f64, inertia: [0.1, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
}

fn main() {}
