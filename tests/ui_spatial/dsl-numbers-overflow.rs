use cogdyn::cog_mechanism;

// Each number is finite, but the mass times the squared COG offset overflows.
cog_mechanism! {
    pub struct Huge;
    spatial;
    link upper { mass: 1e200, inertia: [0.1, 0.1, 0.1], cog: [1e200, 0.0, 0.0] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
}

fn main() {}
