use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Robot;
    // trybuild compiles this file from target/tests/trybuild/cogdyn/.
    urdf: "../../../../tests/ui_spatial/urdf-chain.urdf";
    lock: { flange: 0.0, j2: 0.3 };
    actuated: [j1, j2, flange];
}

fn main() {}
