use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct LoopErrors;
    spatial;
    link a { mass: 1.0, inertia: [0.01, 0.01, 0.01] }
    link b { mass: 1.0, inertia: [0.01, 0.01, 0.01] }
    joint ja: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0], active }
    joint jb: revolute { parent: a, child: b, axis: [1.0, 0.0, 0.0] }
    joint weld: fixed { parent: a, child: b, active }
    loop l1: revolute { parent: a, child: c }
    loop l2: spherical { parent: ground, child: b, axis: [0.0, 0.0, 1.0] }
    loop l3: prismatic { parent: ground, child: b }
    loop l4: revolute { parent: b, child: b, axis: [1.0, 0.0, 0.0] }
}

fn main() {}
