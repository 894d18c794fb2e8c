use cogdyn::cog_mechanism;

cog_mechanism! {
    /// A free joint's parent is the ground.
    pub struct OnLink;
    spatial;
    link torso { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    link arm { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint root: free { child: torso }
    joint hang: free { parent: torso, child: arm }
}

cog_mechanism! {
    /// One floating base, and nothing else on the ground.
    pub struct TwoBases;
    spatial;
    link a { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    link b { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    link c { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint ja: free { child: a }
    joint jb: free { child: b }
    joint jc: revolute { parent: ground, child: c, axis: [0.0, 0.0, 1.0] }
}

cog_mechanism! {
    /// A free joint has no placement or axis.
    pub struct Placed;
    spatial;
    link a { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint ja: free { child: a, axis: [0.0, 0.0, 1.0] }
}

cog_mechanism! {
    /// Loops on a floating base are not supported.
    pub struct Looped;
    spatial;
    link a { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    link b { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    link c { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint ja: free { child: a }
    joint jb: revolute { parent: a, child: b, axis: [0.0, 0.0, 1.0] }
    joint jc: revolute { parent: a, child: c, xyz: [1.0, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
    loop close: spherical { parent: b, child: c, xyz: [1.0, 0.0, 0.0] }
}

cog_mechanism! {
    /// `base:` takes `floating` or `fixed`, next to `urdf:` only.
    pub struct Sideways;
    urdf: "../../../../models/panda.urdf";
    base: sideways;
}

cog_mechanism! {
    pub struct DslBase;
    spatial;
    base: floating;
    link a { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint ja: free { child: a }
}

fn main() {}
