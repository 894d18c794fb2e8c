use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    spatial;
    link upper { mass: 1.0, inertia: [0.1, 0.1], cog: [0.0, 0.0, 0.1] }
    link lower { mass: -1.0, inertia: [0.1, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper }
    joint elbow: revolute { parent: uper, child: lower, axis: [0.0, 0.0, 0.0] }
    frame tip { link: lower, xyz: [0.0, 0.0, k] }
}

fn main() {}
