use cogdyn::cog_mechanism;

// The formula divides by the constant zero once `th1 - th1` folds: an error at the formula.
cog_mechanism! {
    pub struct Arm;
    link l1 { mass: 1.0, inertia: 0.01, cog: [0.1, 0.0] }
    link l2 { mass: 1.0, inertia: 0.01, cog: [0.1, 0.0] }
    joint th1: revolute { parent: ground, child: l1, active }
    joint th2: revolute { parent: l1, child: l2, at: [0.2, 0.0], follows: th1 / (th1 - th1) }
}

fn main() {}
