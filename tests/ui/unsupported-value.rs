use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Arm;
    link upper { mass: "1 kg", inertia: (0.1).abs(), cog: [0.5, 0.0] }
    joint shoulder: revolute { parent: ground, child: upper, angle: 1 % 2 }
}

fn main() {}
