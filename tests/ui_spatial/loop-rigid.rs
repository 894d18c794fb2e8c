use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Rigid;
    spatial;
    link a { mass: 1.0, inertia: [0.01, 0.01, 0.01] }
    link b { mass: 1.0, inertia: [0.01, 0.01, 0.01] }
    joint ja: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0], active }
    joint weld: fixed { parent: a, child: b, xyz: [0.1, 0.0, 0.0] }
    loop close: spherical { parent: a, child: b }
}

fn main() {}
