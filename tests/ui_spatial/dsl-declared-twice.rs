use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    spatial;
    link upper { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    link lower { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    link upper { mass: 2.0, inertia: [0.1, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
    joint elbow: revolute { parent: upper, child: lower, axis: [0.0, 1.0, 0.0] }
    joint shoulder: revolute { parent: ground, child: lower, axis: [0.0, 0.0, 1.0] }
    frame tip { link: lower }
    frame tip { link: upper }
    loop elbow: spherical { parent: ground, child: lower }
}

fn main() {}
