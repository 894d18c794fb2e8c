use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct FourBar;
    link crank { mass: 0.628, inertia: 2.11e-3, cog: [0.1, 0.0] }
    link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.1, 0.0] }
    link rocker { mass: 0.628, inertia: 2.11e-3, cog: [0.1, 0.0] }
    joint A: revolute { parent: ground, child: crank }
    joint B: revolute { parent: crank, child: coupler, at: [0.2, 0.0], follows: -D }
    joint D: revolute { parent: ground, child: rocker, at: [0.2, 0.0], active }
    loop C: revolute { parent: coupler, child: rocker, at: [0.2, 0.0], child_at: [0.2, 0.0] }
}

fn main() {}
