use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Robot;
    // trybuild compiles this file from target/tests/trybuild/cogdyn/.
    urdf: "../../../../tests/ui_spatial/urdf-frame-names.urdf";
}

fn main() {}
