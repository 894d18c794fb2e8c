use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Nothing;
    spatial;
    gravity: [0.0, 0.0, -9.81];
}

fn main() {}
