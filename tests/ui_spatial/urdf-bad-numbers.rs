use cogdyn::cog_mechanism;

// One bad number per file (the reader stops at the first).
cog_mechanism! {
    pub struct Count;
    urdf: "../../../../tests/ui_spatial/urdf-bad-numbers-count.urdf";
}

cog_mechanism! {
    pub struct Range;
    urdf: "../../../../tests/ui_spatial/urdf-bad-numbers-range.urdf";
}

cog_mechanism! {
    pub struct NotFinite;
    urdf: "../../../../tests/ui_spatial/urdf-bad-numbers-nan.urdf";
}

cog_mechanism! {
    pub struct NotANumber;
    urdf: "../../../../tests/ui_spatial/urdf-bad-numbers-text.urdf";
}

fn main() {}
