use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Robot;
    urdf: "../../../../models/puma560.urdf";
    frames: link6;
    actuated: [joint1, 2.0, joint3];
}

fn main() {}
