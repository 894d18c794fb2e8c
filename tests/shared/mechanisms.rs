//! Mechanisms several test binaries (and the benches) share, written once from issue 3's text.
//! Include with `#[path = "shared/mechanisms.rs"] mod mechanisms;` where needed (not part of
//! `common`, so that binaries which do not use them do not compile them).

use cogdyn::cog_mechanism;

cog_mechanism! {
    /// Fig. 4(b): driven at D, cut at C.
    pub struct FourBar;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank   { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link rocker  { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0] }
    joint B: revolute { parent: crank, child: coupler, at: [0.20, 0.0] }
    joint D: revolute { parent: ground, child: rocker, at: [0.20, 0.0], active }
    loop C: revolute { parent: coupler, child: rocker, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}

cog_mechanism! {
    /// Ground pivots (0, 0) and (0.1, 0), proximal links 0.15 m (driven), distal 0.20 m.
    pub struct FiveBar;
    param g = 9.81;
    gravity: [0.0, -g];
    link lprox { mass: 0.2, inertia: 0.2 * 0.15 * 0.15 / 12.0, cog: [0.075, 0.0] }
    link ldist { mass: 0.2, inertia: 0.2 * 0.20 * 0.20 / 12.0, cog: [0.10, 0.0] }
    link rprox { mass: 0.2, inertia: 0.2 * 0.15 * 0.15 / 12.0, cog: [0.075, 0.0] }
    link rdist { mass: 0.2, inertia: 0.2 * 0.20 * 0.20 / 12.0, cog: [0.10, 0.0] }
    joint left: revolute { parent: ground, child: lprox, at: [0.0, 0.0], active }
    joint lelbow: revolute { parent: lprox, child: ldist, at: [0.15, 0.0] }
    joint right: revolute { parent: ground, child: rprox, at: [0.10, 0.0], active }
    joint relbow: revolute { parent: rprox, child: rdist, at: [0.15, 0.0] }
    loop tip: revolute { parent: ldist, child: rdist, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}
