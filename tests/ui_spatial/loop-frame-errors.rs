use cogdyn::cog_mechanism;

cog_mechanism! {
    /// Loop points named by frames: a misspelt frame, and frames on the wrong links.
    pub struct FourBar;
    spatial;
    link crank   { mass: 0.6, inertia: [1e-4, 2e-3, 2e-3], cog: [0.1, 0.0, 0.0] }
    link coupler { mass: 0.6, inertia: [1e-4, 2e-3, 2e-3], cog: [0.1, 0.0, 0.0] }
    link rocker  { mass: 0.6, inertia: [1e-4, 2e-3, 2e-3], cog: [0.1, 0.0, 0.0] }
    joint A: revolute { parent: ground, child: crank, axis: [0.0, 0.0, 1.0] }
    joint B: revolute { parent: crank, child: coupler, xyz: [0.2, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
    joint D: revolute { parent: ground, child: rocker, xyz: [0.2, 0.0, 0.0], axis: [0.0, 0.0, 1.0], active }
    frame coupler_end { link: coupler, xyz: [0.2, 0.0, 0.0] }
    frame rocker_end { link: rocker, xyz: [0.2, 0.0, 0.0] }
    loop C1: revolute { parent: coupler, child: rocker, xyz: coupler_edn, child_xyz: rocker_end, axis: [0.0, 0.0, 1.0] }
    loop C2: revolute { parent: coupler, child: rocker, xyz: rocker_end, child_xyz: coupler_end, axis: [0.0, 0.0, 1.0] }
    loop C3: revolute { parent: ground, child: rocker, xyz: coupler_end, axis: [0.0, 0.0, 1.0] }
}

fn main() {}
