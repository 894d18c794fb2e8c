use cogdyn::cog_mechanism;

// Joints whose <parent> or <child> is missing or impossible.
cog_mechanism! {
    pub struct NoChild;
    urdf: "../../../../tests/ui_spatial/urdf-joint-links-no-child.urdf";
}

cog_mechanism! {
    pub struct NoLinkAttr;
    urdf: "../../../../tests/ui_spatial/urdf-joint-links-no-link.urdf";
}

cog_mechanism! {
    pub struct OwnParent;
    urdf: "../../../../tests/ui_spatial/urdf-joint-links-self.urdf";
}

cog_mechanism! {
    pub struct TwoParents;
    urdf: "../../../../tests/ui_spatial/urdf-joint-links-two-parents.urdf";
}

fn main() {}
