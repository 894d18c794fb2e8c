use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Robot;
    urdf: "../../../../tests/ui_spatial/urdf-cycle-file.urdf";
}

fn main() {}
