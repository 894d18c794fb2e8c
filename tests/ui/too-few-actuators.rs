use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct FiveBar;
    link l1 { mass: 0.2, inertia: 3.75e-4, cog: [0.075, 0.0] }
    link l2 { mass: 0.2, inertia: 6.67e-4, cog: [0.1, 0.0] }
    link r1 { mass: 0.2, inertia: 3.75e-4, cog: [0.075, 0.0] }
    link r2 { mass: 0.2, inertia: 6.67e-4, cog: [0.1, 0.0] }
    joint left: revolute { parent: ground, child: l1, active }
    joint left_elbow: revolute { parent: l1, child: l2, at: [0.15, 0.0] }
    joint right: revolute { parent: ground, child: r1, at: [0.1, 0.0] }
    joint right_elbow: revolute { parent: r1, child: r2, at: [0.15, 0.0] }
    loop tip: revolute { parent: l2, child: r2, at: [0.2, 0.0], child_at: [0.2, 0.0] }
}

fn main() {}
