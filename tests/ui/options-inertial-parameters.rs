use cogdyn::cog_mechanism;

cog_mechanism! {
    /// The planar language has `param`s for mass properties that change at run time.
    #[cogdyn(inertial_parameters = runtime)]
    pub struct Arm;
    link upper { mass: 1.0, inertia: 0.1, cog: [0.1, 0.0] }
    joint shoulder: revolute { parent: ground, child: upper, at: [0.0, 0.0] }
}

fn main() {}
