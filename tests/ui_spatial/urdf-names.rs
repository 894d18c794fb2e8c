use cogdyn::cog_mechanism;

// Missing, empty and repeated names of links and joints.
cog_mechanism! {
    pub struct NoName;
    urdf: "../../../../tests/ui_spatial/urdf-names-no-name.urdf";
}

cog_mechanism! {
    pub struct EmptyName;
    urdf: "../../../../tests/ui_spatial/urdf-names-empty-name.urdf";
}

cog_mechanism! {
    pub struct LinkTwice;
    urdf: "../../../../tests/ui_spatial/urdf-names-link-twice.urdf";
}

cog_mechanism! {
    pub struct JointTwice;
    urdf: "../../../../tests/ui_spatial/urdf-names-joint-twice.urdf";
}

fn main() {}
