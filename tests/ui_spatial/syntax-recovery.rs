use cogdyn::cog_mechanism;

// Both broken items are reported; the joint naming the broken link `upper` is not reported
// as naming an unknown link (the broken item may be what declares it).
cog_mechanism! {
    pub struct Arm;
    spatial;
    link upper { mass 1.0, inertia: [0.1, 0.1, 0.1] }
    link lower { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint shoulder revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
    joint elbow: revolute { parent: upper, child: lower, axis: [0.0, 1.0, 0.0] }
}

fn main() {}
