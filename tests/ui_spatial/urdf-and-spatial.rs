use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Robot;
    spatial;
    urdf: "../../../../models/puma560.urdf";
}

fn main() {}
