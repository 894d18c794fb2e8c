//! The passive four-bar shared by `examples/passive_four_bar.rs` and
//! `examples/four_bar_wall.rs`: the paper's Fig. 4(b) linkage with no actuator (its coordinate,
//! the rocker angle at D, marked `independent`) and a point `s` at the coupler's midpoint, and
//! the sampled simulation both run.

use cogdyn::Mechanism;
use cogdyn::cog_mechanism;
use cogdyn::integrate::{Dopri5Options, State, dopri5};
use cogdyn::nalgebra::{SVector, Vector1};

cog_mechanism! {
    /// The four-bar of Fig. 4(b) with no actuator; `s` is the coupler's midpoint.
    pub struct PassiveFourBar;

    /// Gravity along −y in m/s².
    param g = 9.81;
    gravity: [0.0, -g];

    link crank   { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0], points { s: [0.10, 0.0] } }
    link rocker  { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }

    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0] }
    joint B: revolute { parent: crank, child: coupler, at: [0.20, 0.0] }
    /// The coordinate of the closed mechanism (no actuator anywhere).
    joint D: revolute { parent: ground, child: rocker, at: [0.20, 0.0], independent }

    loop C: revolute { parent: coupler, child: rocker, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}

/// Released from rest at `θD = th0`, no applied torque: `sim` (a tracker with its elements) is
/// integrated by the adaptive Dormand–Prince method with `opts` to each of the examples' sample
/// times; `sample(t, state)` records each. Returns the accepted steps; exits with the error if
/// the integration fails.
pub fn swing(
    sim: &impl Mechanism<f64, 1>,
    th0: f64,
    opts: &Dopri5Options<f64>,
    mut sample: impl FnMut(f64, &State<f64, 1>),
) -> usize {
    let free = |_t: f64, _q: &SVector<f64, 1>, _qd: &SVector<f64, 1>| SVector::<f64, 1>::zeros();
    let mut state = State::new(0.0, Vector1::new(th0), Vector1::new(0.0));
    let mut steps = 0;
    for t in super::support::sample_times() {
        if t > state.t {
            match dopri5(sim, free, state, t, opts) {
                Ok((next, stats)) => {
                    state = next;
                    steps += stats.accepted;
                }
                Err(e) => {
                    eprintln!("error at t = {t}: {e}");
                    std::process::exit(1);
                }
            }
        }
        sample(t, &state);
    }
    steps
}
