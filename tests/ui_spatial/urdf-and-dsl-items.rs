use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Robot;
    urdf: "../../../../models/puma560.urdf";
    link tool { mass: 0.1, inertia: [0.01, 0.01, 0.01] }
    frame tcp { link: link6, xyz: [0.0, 0.0, 0.1] }
}

fn main() {}
