use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Robot;
    urdf: "../../../../tests/ui_spatial/urdf-zero-axis-file.urdf";
}

fn main() {}
