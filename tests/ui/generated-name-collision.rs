use cogdyn::cog_mechanism;

// Links `link1` and `dot_link1` would both generate `cog_jacobian_dot_link1`.
cog_mechanism! {
    pub struct Arm;
    link link1 { mass: 1.0, inertia: 0.01, cog: [0.1, 0.0] }
    link dot_link1 { mass: 1.0, inertia: 0.01, cog: [0.1, 0.0] }
    joint j1: revolute { parent: ground, child: link1, active }
    joint j2: revolute { parent: link1, child: dot_link1, at: [0.2, 0.0], active }
}

fn main() {}
