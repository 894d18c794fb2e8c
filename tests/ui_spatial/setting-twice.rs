use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Robot;
    urdf: "../../../../models/puma560.urdf";
    gravity: [0.0, 0.0, -9.81];
    lock: { joint6: 0.0 };
    gravity: [0.0, 0.0, -9.80665];
    lock: { joint5: 0.0 };
}

fn main() {}
