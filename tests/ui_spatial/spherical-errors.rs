use cogdyn::cog_mechanism;

cog_mechanism! {
    /// A ball joint turns about every axis: it takes no `axis`.
    pub struct WithAxis;
    spatial;
    link a { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint ja: spherical { parent: ground, child: a, axis: [0.0, 0.0, 1.0] }
}

cog_mechanism! {
    /// Nor `independent` or `active`: closed loops take scalar coordinates.
    pub struct Flags;
    spatial;
    link a { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint ja: spherical { parent: ground, child: a, independent, active }
}

cog_mechanism! {
    /// `follows` belongs to the planar language.
    pub struct Follows;
    spatial;
    link a { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint ja: spherical { parent: ground, child: a, follows: 0.0 }
}

cog_mechanism! {
    /// A tree with a ball joint cannot be closed by a loop (yet).
    pub struct Looped;
    spatial;
    link a { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    link b { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint ja: spherical { parent: ground, child: a }
    joint jb: revolute { parent: a, child: b, xyz: [1.0, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
    loop close: spherical { parent: ground, child: b, xyz: [2.0, 0.0, 0.0], child_xyz: [1.0, 0.0, 0.0] }
}

cog_mechanism! {
    /// The planar language has no ball joint.
    pub struct Planar;
    link a { mass: 1.0, inertia: 0.1, cog: [0.0, 0.0] }
    joint ja: spherical { parent: ground, child: a }
}

fn main() {}
