use cogdyn::cog_mechanism;

// XML syntax errors, each with the line it is on.
cog_mechanism! {
    pub struct Unclosed;
    urdf: "../../../../tests/ui_spatial/urdf-xml-errors-unclosed.urdf";
}

cog_mechanism! {
    pub struct Empty;
    urdf: "../../../../tests/ui_spatial/urdf-xml-errors-empty.urdf";
}

cog_mechanism! {
    pub struct DuplicateAttribute;
    urdf: "../../../../tests/ui_spatial/urdf-xml-errors-duplicate-attribute.urdf";
}

cog_mechanism! {
    pub struct Entity;
    urdf: "../../../../tests/ui_spatial/urdf-xml-errors-entity.urdf";
}

cog_mechanism! {
    pub struct Ampersand;
    urdf: "../../../../tests/ui_spatial/urdf-xml-errors-ampersand.urdf";
}

cog_mechanism! {
    pub struct Namespace;
    urdf: "../../../../tests/ui_spatial/urdf-xml-errors-namespace.urdf";
}

cog_mechanism! {
    pub struct Comment;
    urdf: "../../../../tests/ui_spatial/urdf-xml-errors-comment.urdf";
}

cog_mechanism! {
    pub struct Quote;
    urdf: "../../../../tests/ui_spatial/urdf-xml-errors-quote.urdf";
}

cog_mechanism! {
    pub struct SecondRoot;
    urdf: "../../../../tests/ui_spatial/urdf-xml-errors-second-root.urdf";
}

cog_mechanism! {
    pub struct Truncated;
    urdf: "../../../../tests/ui_spatial/urdf-xml-errors-truncated.urdf";
}

cog_mechanism! {
    pub struct Deep;
    urdf: "../../../../tests/ui_spatial/urdf-xml-errors-deep.urdf";
}

cog_mechanism! {
    pub struct NeverClosed;
    urdf: "../../../../tests/ui_spatial/urdf-xml-errors-never-closed.urdf";
}

cog_mechanism! {
    pub struct LtInAttribute;
    urdf: "../../../../tests/ui_spatial/urdf-xml-errors-lt-in-attribute.urdf";
}

cog_mechanism! {
    pub struct UnterminatedComment;
    urdf: "../../../../tests/ui_spatial/urdf-xml-errors-unterminated-comment.urdf";
}

cog_mechanism! {
    pub struct BadName;
    urdf: "../../../../tests/ui_spatial/urdf-xml-errors-bad-name.urdf";
}

fn main() {}
