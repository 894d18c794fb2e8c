//! A floating base compiles and implements `FloatingMechanism` with NQ = NV + 1.
use cogdyn::{FloatingMechanism, cog_mechanism};

cog_mechanism! {
    pub struct Flyer;
    spatial;
    link a { mass: 1.0, inertia: [0.1, 0.2, 0.3], cog: [0.1, 0.0, 0.0] }
    link b { mass: 0.5, inertia: [0.01, 0.02, 0.03] }
    joint ja: free { parent: ground, child: a }
    joint jb: revolute { parent: a, child: b, axis: [0.0, 1.0, 0.0] }
}

fn energy<M: FloatingMechanism<f64, 8, 7>>(m: &M) -> f64 {
    let q = cogdyn::nalgebra::SVector::<f64, 8>::from_column_slice(&[0., 0., 0., 0., 0., 0., 1., 0.3]);
    m.potential_energy(&q)
}

fn main() {
    assert_eq!((Flyer::<f64>::NQ, Flyer::<f64>::NV), (8, 7));
    let _ = energy(&Flyer::new());
    // A fixed-base signature does not fit: `q` has NQ entries.
    let q = cogdyn::nalgebra::SVector::<f64, 7>::zeros();
    let _ = Flyer::new().mass_matrix(&q);
}
