use cogdyn::cog_mechanism;

// A file that is XML but not a robot.
cog_mechanism! {
    pub struct NotRobot;
    urdf: "../../../../tests/ui_spatial/urdf-structure-not-robot.urdf";
}

cog_mechanism! {
    pub struct NoLink;
    urdf: "../../../../tests/ui_spatial/urdf-structure-no-link.urdf";
}

fn main() {}
