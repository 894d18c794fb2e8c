use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Robot;
    urdf: "../../../../models/puma560.urdf";
    root: 0;
}

fn main() {}
