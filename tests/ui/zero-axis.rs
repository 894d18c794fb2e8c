use cogdyn::cog_mechanism;

cog_mechanism! {
    pub struct Slider;
    link cart { mass: 1.0, inertia: 0.1, cog: [0.0, 0.0] }
    joint x: prismatic { parent: ground, child: cart, axis: [0.0, 0.0] }
}

fn main() {}
