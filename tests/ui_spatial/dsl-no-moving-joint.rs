use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Statue;
    spatial;
    link base { mass: 1.0, inertia: [0.1, 0.1, 0.1] }
    joint weld: fixed { parent: ground, child: base }
}

fn main() {}
