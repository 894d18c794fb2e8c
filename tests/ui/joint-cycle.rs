use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Loop;
    link base { mass: 1.0, inertia: 0.1, cog: [0.0, 0.0] }
    link a { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] }
    link b { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] }
    joint j0: revolute { parent: ground, child: base }
    joint ja: revolute { parent: b, child: a }
    joint jb: revolute { parent: a, child: b }
}

fn main() {}
