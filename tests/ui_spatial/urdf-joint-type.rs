use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct NoType;
    urdf: "../../../../tests/ui_spatial/urdf-joint-type-missing.urdf";
}

cog_mechanism! {
    pub struct Unknown;
    urdf: "../../../../tests/ui_spatial/urdf-joint-type-unknown.urdf";
}

fn main() {}
