use cogdyn::cog_mechanism;

// `independent` on a loop-closing joint.
cog_mechanism! {
    pub struct OnLoop;
    link crank { mass: 0.628, inertia: 2.11e-3, cog: [0.1, 0.0] }
    link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.1, 0.0] }
    link rocker { mass: 0.628, inertia: 2.11e-3, cog: [0.1, 0.0] }
    joint A: revolute { parent: ground, child: crank }
    joint B: revolute { parent: crank, child: coupler, at: [0.2, 0.0] }
    joint D: revolute { parent: ground, child: rocker, at: [0.2, 0.0], independent }
    loop C: revolute { parent: coupler, child: rocker, at: [0.2, 0.0], child_at: [0.2, 0.0], independent }
}

// Two coordinates chosen for one degree of freedom: the second is pointed at.
cog_mechanism! {
    pub struct TooMany;
    link crank { mass: 0.628, inertia: 2.11e-3, cog: [0.1, 0.0] }
    link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.1, 0.0] }
    link rocker { mass: 0.628, inertia: 2.11e-3, cog: [0.1, 0.0] }
    joint A: revolute { parent: ground, child: crank, independent }
    joint B: revolute { parent: crank, child: coupler, at: [0.2, 0.0] }
    joint D: revolute { parent: ground, child: rocker, at: [0.2, 0.0], independent }
    loop C: revolute { parent: coupler, child: rocker, at: [0.2, 0.0], child_at: [0.2, 0.0] }
}

// A tree has no choice to make.
cog_mechanism! {
    pub struct Tree;
    link link1 { mass: 1.0, inertia: 0.01, cog: [0.1, 0.0] }
    joint j1: revolute { parent: ground, child: link1, independent }
}

// With `follows`, the joints without it are the coordinates.
cog_mechanism! {
    pub struct Explicit;
    link crank { mass: 0.628, inertia: 2.11e-3, cog: [0.1, 0.0] }
    link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.1, 0.0] }
    link rocker { mass: 0.628, inertia: 2.11e-3, cog: [0.1, 0.0] }
    joint A: revolute { parent: ground, child: crank, follows: D }
    joint B: revolute { parent: crank, child: coupler, at: [0.2, 0.0], follows: -D }
    joint D: revolute { parent: ground, child: rocker, at: [0.2, 0.0], independent }
    loop C: revolute { parent: coupler, child: rocker, at: [0.2, 0.0], child_at: [0.2, 0.0] }
}

fn main() {}
