use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct FourBar;
    link crank { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] }
    link coupler { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] }
    joint a: revolute { parent: ground, child: crank, active }
    joint b: revolute { parent: crank, child: coupler, at: [1.0, 0.0] }
    joint d: revolute { parent: ground, child: coupler, at: [2.0, 0.0] }
}

fn main() {}
