use cogdyn::cog_mechanism;

// Each loop kind takes its own fields: a prismatic one needs an axis and takes `child_rpy`, a
// fixed one has no axis, a revolute one takes `child_axis`, not `child_rpy`.
cog_mechanism! {
    pub struct PrismaticWithoutAxis;
    spatial;
    link a { mass: 1.0, inertia: [0.01, 0.01, 0.01] }
    link b { mass: 1.0, inertia: [0.01, 0.01, 0.01] }
    joint j1: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0] }
    joint j2: revolute { parent: a, child: b, xyz: [0.1, 0.0, 0.0], axis: [0.0, 0.0, 1.0], active }
    loop s: prismatic { parent: ground, child: b }
}

cog_mechanism! {
    pub struct FixedWithAxis;
    spatial;
    link a { mass: 1.0, inertia: [0.01, 0.01, 0.01] }
    joint j1: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0], active }
    loop w: fixed { parent: ground, child: a, axis: [0.0, 0.0, 1.0] }
}

cog_mechanism! {
    pub struct RevoluteWithChildRpy;
    spatial;
    link a { mass: 1.0, inertia: [0.01, 0.01, 0.01] }
    joint j1: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0], active }
    loop r: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0], child_rpy: [0.0, 0.0, 0.1] }
}

cog_mechanism! {
    pub struct PrismaticWithChildAxis;
    spatial;
    link a { mass: 1.0, inertia: [0.01, 0.01, 0.01] }
    joint j1: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0], active }
    loop p: prismatic { parent: ground, child: a, axis: [1.0, 0.0, 0.0], child_axis: [1.0, 0.0, 0.0] }
}

cog_mechanism! {
    pub struct UnknownKind;
    spatial;
    link a { mass: 1.0, inertia: [0.01, 0.01, 0.01] }
    joint j1: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0], active }
    loop u: planar { parent: ground, child: a }
}

fn main() {}
