use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    /// Defaults count: a mechanism must be valid as declared.
    param inertia = 0.0;
    link upper { mass: 1.0, inertia: inertia, cog: [0.5, 0.0] }
    joint shoulder: revolute { parent: ground, child: upper }
}

fn main() {}
