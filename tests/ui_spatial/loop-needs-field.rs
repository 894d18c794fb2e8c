use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Loops;
    spatial;
    link a { mass: 1.0, inertia: [0.01, 0.01, 0.01] }
    link b { mass: 1.0, inertia: [0.01, 0.01, 0.01] }
    joint ja: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0], active }
    joint jb: revolute { parent: a, child: b, axis: [1.0, 0.0, 0.0] }
    loop l1: spherical { child: b }
    loop l2: revolute { parent: ground, child: b }
    loop l3: spherical { parent: a, child: b, child_axis: [0.0, 0.0, 1.0] }
}

fn main() {}
