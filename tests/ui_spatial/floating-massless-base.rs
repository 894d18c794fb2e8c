use cogdyn::cog_mechanism;

cog_mechanism! {
    /// A massless root link with a single joint below it, floated: H would be singular.
    pub struct Hub;
    urdf: "../../../../tests/ui_spatial/floating-massless-base.urdf";
    base: floating;
}

fn main() {}
