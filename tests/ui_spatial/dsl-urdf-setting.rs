use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    spatial;
    root: "upper";
    lock: { shoulder: 0.0 };
    link upper { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
}

fn main() {}
