use cogdyn::cog_mechanism;

// Two coordinates chosen for one degree of freedom: the second is pointed at.
cog_mechanism! {
    pub struct TooMany;
    spatial;
    link crank { mass: 0.628, inertia: [1e-3, 2.11e-3, 2.11e-3], cog: [0.1, 0.0, 0.0] }
    link coupler { mass: 0.628, inertia: [1e-3, 2.11e-3, 2.11e-3], cog: [0.1, 0.0, 0.0] }
    link rocker { mass: 0.628, inertia: [1e-3, 2.11e-3, 2.11e-3], cog: [0.1, 0.0, 0.0] }
    joint A: revolute { parent: ground, child: crank, axis: [0.0, 0.0, 1.0], independent }
    joint B: revolute { parent: crank, child: coupler, xyz: [0.2, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
    joint D: revolute { parent: ground, child: rocker, xyz: [0.2, 0.0, 0.0], axis: [0.0, 0.0, 1.0], independent }
    loop C: revolute {
        parent: coupler, child: rocker, xyz: [0.2, 0.0, 0.0], child_xyz: [0.2, 0.0, 0.0],
        axis: [0.0, 0.0, 1.0]
    }
}

// A tree has no choice to make.
cog_mechanism! {
    pub struct Tree;
    spatial;
    link l1 { mass: 1.0, inertia: [0.01, 0.01, 0.01], cog: [0.1, 0.0, 0.0] }
    joint j1: revolute { parent: ground, child: l1, axis: [0.0, 0.0, 1.0], independent }
}

// The list form belongs to a URDF import.
cog_mechanism! {
    pub struct ListInDsl;
    spatial;
    independent: [j1];
    link l1 { mass: 1.0, inertia: [0.01, 0.01, 0.01], cog: [0.1, 0.0, 0.0] }
    joint j1: revolute { parent: ground, child: l1, axis: [0.0, 0.0, 1.0] }
}

// A URDF import names a joint that is not a coordinate, with a suggestion.
cog_mechanism! {
    pub struct UrdfUnknown;
    urdf: "../../../../tests/fixtures/urdf/four_bar_tree.urdf";
    independent: [DD];
    loop C: revolute {
        parent: coupler, child: rocker, xyz: [0.20, 0.0, 0.0], child_xyz: [0.20, 0.0, 0.0],
        axis: [0.0, 0.0, 1.0]
    }
}

fn main() {}
