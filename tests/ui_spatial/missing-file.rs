use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Robot;
    urdf: "models/no-such-robot.urdf";
}

fn main() {}
