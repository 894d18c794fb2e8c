use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Hand;
    urdf: "../../../../models/panda.urdf";
    actuated: [panda_finger_joint1, panda_finger_joint2];
}

fn main() {}
