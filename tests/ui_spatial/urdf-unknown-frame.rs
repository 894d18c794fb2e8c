use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Robot;
    // trybuild compiles this file from target/tests/trybuild/cogdyn/.
    urdf: "../../../../tests/ui_spatial/urdf-chain.urdf";
    tip: "b";
    frames: [tool, b, tol];
}

fn main() {}
