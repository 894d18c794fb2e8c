use cogdyn::cog_mechanism;

// A broken default is reported once, at the default; the parameter's uses add nothing.
cog_mechanism! {
    pub struct Arm;
    spatial;
    param m = 1.0 / 0.0;
    link upper { mass: m, inertia: [0.1 * m, 0.1, 0.1] }
    joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
}

fn main() {
    let _ = Arm::new();
}
