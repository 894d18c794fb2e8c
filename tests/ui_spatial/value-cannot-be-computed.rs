use cogdyn::cog_mechanism;

// Finite with the default (l = 0), but the constant factor 1e200 · 1e200 overflows.
cog_mechanism! {
    pub struct Arm;
    spatial;
    param l = 0.0;
    link upper { mass: 1.0, inertia: [0.1, 0.1, 0.1], cog: [1e200 * (1e200 * l), 0.0, 0.0] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
}

fn main() {}
