use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    spatial;
    link upper { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    link tool { mass: 0.1, inertia: [0.01, 0.01, 0.01] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
    joint flange: fixed { parent: upper, child: tool, axis: [0.0, 0.0, 1.0] }
}

fn main() {}
