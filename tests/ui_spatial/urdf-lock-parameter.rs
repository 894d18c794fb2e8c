use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Robot;
    urdf: "../../../../models/puma560.urdf";
    param wrist = 0.5;
    lock: { joint6: wrist };
}

fn main() {}
