//! Spatial loop mechanisms that several test binaries use, written once. Include with
//! `#[path = "shared/spatial_loops.rs"] mod spatial_loops;`.

use cogdyn::cog_mechanism;

cog_mechanism! {
    /// A single spatial loop of seven revolute axes in general position, closed at `q = 0`:
    /// crank A (z) → spherical B (x, y, z) → coupler, rocker D (tilted axis) → roll E (along
    /// the rocker), closed by a revolute C between coupler and fork about a skew axis.
    pub struct SpatialLoop;
    spatial;
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
    link crank   { mass: 0.8, inertia: [0.001, 0.0001, 0.0, 0.002, 0.0, 0.0025], cog: [0.075, 0.01, 0.0] }
    link bx      { mass: 0.02, inertia: [1e-6, 1e-6, 1e-6] }
    link by      { mass: 0.02, inertia: [1e-6, 1e-6, 1e-6] }
    link coupler { mass: 1.1, inertia: [0.0005, 0.0, 0.0001, 0.008, 0.0, 0.0082], cog: [0.15, 0.0, 0.01] }
    link rocker  { mass: 0.6, inertia: [0.002, 0.0021, 0.0003], cog: [0.0, 0.0, 0.05] }
    link fork    { mass: 0.3, inertia: [0.0009, 0.0002, 0.0, 0.001, 0.0, 0.0005], cog: [0.01, 0.0, 0.15] }
    joint A: revolute { parent: ground, child: crank, axis: [0.0, 0.0, 1.0], active }
    joint Bx: revolute { parent: crank, child: bx, xyz: [0.15, 0.0, 0.0], axis: [1.0, 0.0, 0.0] }
    joint By: revolute { parent: bx, child: by, axis: [0.0, 1.0, 0.0] }
    joint Bz: revolute { parent: by, child: coupler, axis: [0.0, 0.0, 1.0] }
    joint D: revolute { parent: ground, child: rocker, xyz: [0.45, 0.0, -0.2], axis: [0.0, 1.0, 0.3] }
    joint E: revolute { parent: rocker, child: fork, axis: [0.0, 0.0, 1.0] }
    loop C: revolute {
        parent: coupler, child: fork, xyz: [0.3, 0.0, 0.0], child_xyz: [0.0, 0.0, 0.2],
        axis: [0.0, 0.6, 0.8]
    }
}

cog_mechanism! {
    /// The same linkage closed by a spherical joint at C (3 rows): 3 degrees of freedom, the
    /// crank, the coupler's spin about BC and the fork's roll (both idle motions) actuated.
    pub struct SpatialLoopSpherical;
    spatial;
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
    link crank   { mass: 0.8, inertia: [0.001, 0.0001, 0.0, 0.002, 0.0, 0.0025], cog: [0.075, 0.01, 0.0] }
    link bx      { mass: 0.02, inertia: [1e-6, 1e-6, 1e-6] }
    link by      { mass: 0.02, inertia: [1e-6, 1e-6, 1e-6] }
    link coupler { mass: 1.1, inertia: [0.0005, 0.0, 0.0001, 0.008, 0.0, 0.0082], cog: [0.15, 0.0, 0.01] }
    link rocker  { mass: 0.6, inertia: [0.002, 0.0021, 0.0003], cog: [0.0, 0.0, 0.05] }
    link fork    { mass: 0.3, inertia: [0.0009, 0.0002, 0.0, 0.001, 0.0, 0.0005], cog: [0.01, 0.0, 0.15] }
    joint A: revolute { parent: ground, child: crank, axis: [0.0, 0.0, 1.0], active }
    joint Bx: revolute { parent: crank, child: bx, xyz: [0.15, 0.0, 0.0], axis: [1.0, 0.0, 0.0], active }
    joint By: revolute { parent: bx, child: by, axis: [0.0, 1.0, 0.0] }
    joint Bz: revolute { parent: by, child: coupler, axis: [0.0, 0.0, 1.0] }
    joint D: revolute { parent: ground, child: rocker, xyz: [0.45, 0.0, -0.2], axis: [0.0, 1.0, 0.3] }
    joint E: revolute { parent: rocker, child: fork, axis: [0.0, 0.0, 1.0], active }
    loop C: spherical { parent: coupler, child: fork, xyz: [0.3, 0.0, 0.0], child_xyz: [0.0, 0.0, 0.2] }
}

/// Issue 10's turntable four-bar, the four-bar in the table's xy plane, with the table turning
/// about `axis` (a unit vector, world frame): `turntable_four_bar!(doc, Name, [x, y, z], items)`,
/// `items` added to the definition. 2 degrees of freedom for every axis; unless the axis is z,
/// the loop's out-of-plane gap is redundant only in a frame that turns with the table.
macro_rules! turntable_four_bar {
    ($doc:literal, $name:ident, $axis:tt $(, $($extra:tt)*)?) => {
        cog_mechanism! {
            #[doc = $doc]
            pub struct $name;
            spatial;
            param g = 9.81;
            gravity: [0.0, -g, 0.0];
            link table   { mass: 2.0, inertia: [0.05, 0.04, 0.03], cog: [0.1, 0.02, 0.0] }
            link crank   { mass: 0.628, inertia: [1.0e-4, 2.2e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
            link coupler { mass: 0.628, inertia: [2.0e-4, 2.3e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
            link rocker  { mass: 0.628, inertia: [3.0e-4, 2.4e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
            joint T: revolute { parent: ground, child: table, axis: $axis, active }
            joint A: revolute { parent: table, child: crank, axis: [0.0, 0.0, 1.0] }
            joint B: revolute { parent: crank, child: coupler, xyz: [0.20, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
            joint D: revolute { parent: table, child: rocker, xyz: [0.20, 0.0, 0.0], axis: [0.0, 0.0, 1.0], active }
            loop C: revolute {
                parent: coupler, child: rocker, xyz: [0.20, 0.0, 0.0], child_xyz: [0.20, 0.0, 0.0],
                axis: [0.0, 0.0, 1.0]
            }
            $($($extra)*)?
        }
    };
}

turntable_four_bar!(
    "Issue 10's turntable: the table turning about the world x axis (in the four-bar's plane).",
    TurntableFourBar,
    [1.0, 0.0, 0.0],
    frame mid { link: coupler, xyz: [0.10, 0.0, 0.0] }
);
