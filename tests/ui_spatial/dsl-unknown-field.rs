use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    spatial;
    link upper { mass: 1.0, inertia: [0.1, 0.1, 0.1], com: [0.0, 0.0, 0.1] }
    link lower { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0], origin: [0.0, 0.0, 0.0] }
    joint elbow: revolute { parent: upper, child: lower, axis: [0.0, 1.0, 0.0], active }
    frame tip { link: lower, axis: [0.0, 0.0, 1.0] }
    loop close: spherical { parent: ground, child: lower, at: [0.0, 0.0, 0.0] }
}

fn main() {}
