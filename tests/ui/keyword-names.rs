use cogdyn::cog_mechanism;

// Raw identifiers are names like any other: `r#type` is the joint `type` (its local is
// renamed, the generated items read `cog_pose_r#loop` as `cog_pose_loop`); here only the
// unrelated mistake is reported.
cog_mechanism! {
    pub struct Arm;
    param r#match = 1.0;
    link r#loop { mass: r#match, inertia: 0.01, cog: [0.1, 0.0], points { r#fn: [0.2, 0.0] } }
    joint r#type: revolute { parent: ground, child: r#loop, active }
    joint extra: revolute { parent: ground, child: missing, active }
}

fn main() {
    let _ = Arm::new();
}
