use cogdyn::cog_mechanism;

// Broken <inertial> elements.
cog_mechanism! {
    pub struct NoMass;
    urdf: "../../../../tests/ui_spatial/urdf-inertial-no-mass.urdf";
}

cog_mechanism! {
    pub struct NoValue;
    urdf: "../../../../tests/ui_spatial/urdf-inertial-no-value.urdf";
}

cog_mechanism! {
    pub struct NegativeMass;
    urdf: "../../../../tests/ui_spatial/urdf-inertial-negative-mass.urdf";
}

cog_mechanism! {
    pub struct NoInertia;
    urdf: "../../../../tests/ui_spatial/urdf-inertial-no-inertia.urdf";
}

cog_mechanism! {
    pub struct NoIxy;
    urdf: "../../../../tests/ui_spatial/urdf-inertial-no-ixy.urdf";
}

fn main() {}
