use cogdyn::cog_mechanism;

cog_mechanism! {
    #[cogdyn(inertial_parameters = runtim)]
    pub struct Typo;
    spatial;
    link upper { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
}

cog_mechanism! {
    #[cogdyn(inertial_parameters = "runtime")]
    pub struct Quoted;
    spatial;
    link upper { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
}

cog_mechanism! {
    #[cogdyn(inertial_parameters = runtime, inertial_parameters = constant)]
    pub struct Twice;
    spatial;
    link upper { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
}

cog_mechanism! {
    /// The field holds every link's mass properties: a `param` in them is refused.
    #[cogdyn(inertial_parameters = runtime)]
    pub struct WithParam;
    spatial;
    param m = 1.0;
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
    link upper { mass: m, inertia: [0.1, 0.1, 0.1] }
    link lower { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
    joint elbow: revolute { parent: upper, child: lower, xyz: [0.3, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
}

cog_mechanism! {
    /// Without the option there is no field.
    pub struct Constant;
    spatial;
    link upper { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
}

fn main() {
    let mut c = Constant::new();
    c.inertial_parameters[0] = 2.0;
}
