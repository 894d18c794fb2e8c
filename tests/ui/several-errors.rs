use cogdyn::cog_mechanism;

// Every problem is reported in one build, in source order.
cog_mechanism! {
    pub struct TwoLink;
    param g = 9.81;
    gravity: [0.0, -g, 0.0];
    link link1 { mass: 0.0, inertia: 1.29e-5, cog: [0.05, 0.0] }
    link link2 { mas: 1.54e-2, inertia: 1.29e-5, cog: [0.05, 0.0] }
    joint th1: revolute { parent: ground, child: link1, active }
    joint th2: revolute { parent: lnk1, child: link2, at: [0.10, 0.0], angle: gg, active }
}

fn main() {}
