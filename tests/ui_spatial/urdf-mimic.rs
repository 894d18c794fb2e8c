use cogdyn::cog_mechanism;

// Broken <mimic> elements.
cog_mechanism! {
    pub struct NoJoint;
    urdf: "../../../../tests/ui_spatial/urdf-mimic-no-joint.urdf";
}

cog_mechanism! {
    pub struct Itself;
    urdf: "../../../../tests/ui_spatial/urdf-mimic-itself.urdf";
}

cog_mechanism! {
    pub struct Cycle;
    urdf: "../../../../tests/ui_spatial/urdf-mimic-cycle.urdf";
}

fn main() {}
