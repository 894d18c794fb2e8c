use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Robot;
    urdf: "../../../../models/puma560.urdf";
    lock: { joint9: 0.0 };
    actuated: [joint1, joint2, jont3];
}

fn main() {}
