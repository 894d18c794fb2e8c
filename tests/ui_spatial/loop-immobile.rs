use cogdyn::cog_mechanism;

cog_mechanism! {
    /// Three tree joints about different axes cannot take a 5-row revolute closure.
    pub struct Immobile;
    spatial;
    link a { mass: 1.0, inertia: [0.01, 0.01, 0.01], cog: [0.1, 0.0, 0.0] }
    link b { mass: 1.0, inertia: [0.01, 0.01, 0.01], cog: [0.1, 0.0, 0.0] }
    link c { mass: 1.0, inertia: [0.01, 0.01, 0.01], cog: [0.1, 0.0, 0.0] }
    joint ja: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0], active }
    joint jb: revolute { parent: a, child: b, xyz: [0.2, 0.0, 0.0], axis: [1.0, 0.0, 0.0] }
    joint jc: revolute { parent: ground, child: c, xyz: [0.2, 0.0, 0.0], axis: [0.0, 1.0, 0.0] }
    loop close: revolute { parent: b, child: c, xyz: [0.2, 0.0, 0.0], child_xyz: [0.2, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
}

fn main() {}
