use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    spatial;
    link a { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    link b { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint ja: revolute { parent: b, child: a, axis: [0.0, 0.0, 1.0] }
    joint jb: revolute { parent: a, child: b, axis: [0.0, 0.0, 1.0] }
}

fn main() {}
