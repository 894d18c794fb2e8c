use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    spatial;
    gravity: -9.81;
    link upper { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
}

cog_mechanism! {
    pub struct Other;
    spatial;
    gravity: [0.0, -9.81];
    link upper { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
}

fn main() {}
