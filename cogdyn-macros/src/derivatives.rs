//! Derivatives of the dynamics and the Coriolis matrix, for both languages, from the symbolic
//! `τ`. By default every entry is a forward-mode derivative of the same expressions the inverse
//! dynamics emits ([`crate::sym::Graph::diff`]), so the derivative kernels share `τ`'s sines,
//! rotations and velocities, and a coordinate only reaches the bodies it moves (derivatives of
//! the expressions that do not depend on it are the constant zero, never computed). A back end
//! may offer closed forms of `(∂τ/∂q, ∂τ/∂q̇)` and of `C` ([`Inputs::closed_form`],
//! [`Inputs::coriolis_closed_form`]: the spatial one's world-frame spatial algebra); each is
//! emitted instead where it saves at least 12% of the operations ([`cheaper`]).
//!
//! - `∂τ/∂q`, `∂τ/∂q̇`: the partial derivatives of `τ(q, q̇, q̈)` (`∂τ/∂q̈ = H`);
//! - `∂g/∂q`: of the gravity torques;
//! - `C(q, q̇) = ½ ∂τ/∂q̇`: the Christoffel form. `τ` depends on `q̇` only through the velocity
//!   part of the bias, `c(q, q̇) = Σ_jk Γ_ijk q̇_j q̇_k` with the Christoffel symbols of the first
//!   kind `Γ_ijk = ½ (∂H_ij/∂q_k + ∂H_ik/∂q_j − ∂H_jk/∂q_i)`, which are symmetric in `j, k`; so
//!   `∂c_i/∂q̇_j = 2 Σ_k Γ_ijk q̇_k = 2 C_ij`. Hence `C q̇ = c` and `Ḣ − 2C` is skew-symmetric.
//! - `∂q̈/∂q = −H⁻¹ ∂τ/∂q`, `∂q̈/∂q̇ = −H⁻¹ ∂τ/∂q̇` at `q̈ = FD(q, q̇, τ)`, and `∂q̈/∂τ = H⁻¹`
//!   (differentiating `τ = ID(q, q̇, FD(q, q̇, τ))`), in the runtime-facing methods.

use proc_macro2::TokenStream;
use quote::quote;

use crate::emit::{Args, Backend, Kernel, Shape};
use crate::sym::{Graph, NodeId};

/// A tangent direction of the configuration: `d/dδ = Σ c · ∂/∂x` over `(x, c)`, variables `x`
/// with coefficient expressions `c`. A plain coordinate is `[(θ_k, 1)]`; a floating base's
/// rotation `δθ_k` (base frame, `q ⊕ δθ e_k`) moves the quaternion `u` as `½ u ⊗ (e_k, 0)`.
pub type Direction = Vec<(NodeId, NodeId)>;

/// The symbolic inputs: `τ`, `B` and `g` over the coordinates, the configuration's tangent
/// directions (one per velocity coordinate) and the velocity variables.
pub struct Inputs<'a> {
    pub tau: &'a [NodeId],
    pub bias: &'a [NodeId],
    pub grav: &'a [NodeId],
    pub q: &'a [Direction],
    pub qd: &'a [NodeId],
    /// Whether to emit the Christoffel `coriolis_matrix` `½ ∂B/∂q̇`: only where `q̇` are the
    /// coordinates' true rates. A floating base's body-frame twist is not (its `½ ∂B/∂v` has
    /// `C v = B − g` but not `Ḣ − 2C` skew-symmetric): the spatial back end emits the
    /// spatial-algebra form there instead.
    pub coriolis: bool,
    /// A closed form of `(∂τ/∂q, ∂τ/∂q̇)` (row-major, one matrix after the other) that a back end
    /// can build from its own structure (the spatial one: [`crate::spatial`]'s world-frame
    /// spatial algebra); the kernel emits it instead of the forward-mode derivatives of `τ`
    /// where it saves enough operations ([`cheaper`]).
    pub closed_form: Option<Vec<NodeId>>,
    /// With `coriolis`: a back end's own form of the same Christoffel `C` (the spatial one: the
    /// world-frame `Σ_k J_kᵀ (I_k J̇_k + B_k J_k)`, which equals it for holonomic coordinates),
    /// emitted instead of `½ ∂B/∂q̇` where it saves enough operations ([`cheaper`]).
    pub coriolis_closed_form: Option<Vec<NodeId>>,
    /// The entries of `H`'s upper triangle that are not structurally zero (as given to
    /// [`crate::emit::forward_dynamics`]) and the statement budget: `H⁻¹`'s factorisation.
    pub nonzero: &'a [(usize, usize)],
    pub max_statements: usize,
}

/// `[(x, 1)]` per variable: the directions of plain coordinates.
pub fn plain_directions(g: &Graph, vars: &[NodeId]) -> Vec<Direction> {
    vars.iter().map(|&x| vec![(x, g.one())]).collect()
}

/// Every derivative method of a tree: the kernels (returned first, any `SimdReal` scalar) and
/// the real-scalar methods; `graph` is the back end's symbolic engine.
pub fn emit<B: Backend>(
    b: &mut B,
    graph: fn(&mut B) -> &mut Graph,
    x: &Inputs,
) -> (TokenStream, TokenStream) {
    let mut out = TokenStream::new();
    for k in kernels(graph(b), x) {
        out.extend(crate::emit::method(b, k));
    }
    (out, real_methods(b, x))
}

/// `[d e_i/dδ_k]` along tangent directions, row-major.
fn directional_jacobian(g: &mut Graph, es: &[NodeId], dirs: &[Direction]) -> Vec<NodeId> {
    let mut out = Vec::with_capacity(es.len() * dirs.len());
    for &e in es {
        for dir in dirs {
            let terms: Vec<NodeId> = dir
                .iter()
                .map(|&(x, c)| {
                    let d = g.diff(e, x);
                    g.mul(c, d)
                })
                .collect();
            out.push(g.sum(&terms));
        }
    }
    out
}

/// Whether a back end's world-frame closed form (`ops` operations) is emitted instead of the
/// derivatives of `τ`'s own link-frame expressions (`reference`): only when it saves at least
/// 12%. Its temporaries live longer (composites accumulated from the leaves, world-frame
/// 6-vectors), so an operation costs more time. The margin comes from the first side-by-side
/// runs (`scripts/bench_vs_pinocchio.sh`, cogdyn's minima, three runs a side, AMD EPYC; the same
/// unchanged kernel moves by about 2% between runs there): the Panda's `∂τ` with 11% fewer
/// operations ran 3% slower, chain8's with 29% fewer 15% faster, tree31's with 21% fewer 3%
/// faster, chain8's `C` with 14% fewer 14% faster. A heuristic, not a measurement per model.
fn cheaper(ops: usize, reference: usize) -> bool {
    (ops as f64) <= 0.88 * reference as f64
}

/// The operations the emitted code for `outputs` executes.
fn ops(g: &Graph, outputs: &[NodeId]) -> usize {
    crate::sym::emit(g, outputs, &crate::sym::EmitOptions::default())
        .ops
        .total()
}

/// `[∂e_i/∂x_k]`, row-major (`i` rows, `k` columns).
fn jacobian(g: &mut Graph, es: &[NodeId], xs: &[NodeId]) -> Vec<NodeId> {
    es.iter()
        .flat_map(|&e| xs.iter().map(move |&x| (e, x)))
        .collect::<Vec<_>>()
        .into_iter()
        .map(|(e, x)| g.diff(e, x))
        .collect()
}

/// The kernels `inverse_dynamics_derivatives`, `gravity_torques_derivative` and
/// `coriolis_matrix` (any `SimdReal` scalar).
fn kernels(g: &mut Graph, x: &Inputs) -> Vec<Kernel> {
    let n = x.tau.len();
    let id = inverse_dynamics_derivatives(g, x);
    let dg = directional_jacobian(g, x.grav, x.q);
    let mut out = vec![
        id,
        Kernel::new(
            "gravity_torques_derivative",
            Args::Q,
            dg,
            Shape::Matrix(n, n),
            vec![
                "`∂g/∂q` of `gravity_torques` (entry `(i, k)` is `∂g_i/∂q_k`; for a floating base, along `q ⊕ δ e_k`).".into(),
                "Symmetric for a fixed base (`g = ∂V/∂q`); not in a floating base's tangent space.".into(),
            ],
        ),
    ];
    if !x.coriolis {
        return out;
    }
    let dc = jacobian(g, x.bias, x.qd);
    let mut coriolis: Vec<NodeId> = dc.into_iter().map(|d| g.scale(0.5, d)).collect();
    let mut doc = coriolis_doc(false);
    if let Some(closed) = &x.coriolis_closed_form {
        let (christoffel, spatial) = (ops(g, &coriolis), ops(g, closed));
        if cheaper(spatial, christoffel) {
            coriolis.clone_from(closed);
            doc.truncate(4);
            doc.push(
                "Computed by world-frame spatial algebra, `C = Σ_k J_kᵀ (I_k J̇_k + B_k J_k)` with"
                    .into(),
            );
            doc.push("`B_k = ½ ((v_k ×*) I_k − I_k (v_k ×) + (I_k v_k) ×̄*)` (Pinocchio's `computeCoriolisMatrix`),".into());
            doc.push("which is the Christoffel form for these coordinates".into());
        } else {
            doc.push(String::new());
        }
        doc.push(format!(
            "(about {christoffel} operations as `½ ∂B/∂q̇`, {spatial} by spatial algebra: the latter is emitted when it saves 12% or more)."
        ));
    }
    out.push(Kernel::new(
        "coriolis_matrix",
        Args::QQd,
        coriolis,
        Shape::Matrix(n, n),
        doc,
    ));
    out
}

/// The doc lines of `coriolis_matrix`: the Christoffel form `½ ∂B/∂q̇` (`spatial = false`), or
/// the spatial-algebra form of a floating base or ball joints (`cogdyn-macros`'
/// `spatial::coriolis`).
pub fn coriolis_doc(spatial: bool) -> Vec<String> {
    if !spatial {
        return vec![
            "Coriolis matrix `C(q, q̇)` in the Christoffel form, `C_ij = Σ_k Γ_ijk q̇_k` with".into(),
            "`Γ_ijk = ½ (∂H_ij/∂q_k + ∂H_ik/∂q_j − ∂H_jk/∂q_i)`: `C q̇` is the velocity part of the".into(),
            "bias (`bias − gravity_torques`) and `Ḣ − 2C` is skew-symmetric.".into(),
            String::new(),
            "Computed as `½ ∂B/∂q̇`: the velocity part of `B` is `Σ_jk Γ_ijk q̇_j q̇_k`, and `Γ_ijk` is".into(),
            "symmetric in `j, k`.".into(),
        ];
    }
    vec![
        "Coriolis matrix `C(q, v)`: `C v` is the velocity part of the bias (`bias − gravity_torques`)".into(),
        "and `Ḣ − 2C` is skew-symmetric (`Ḣ` along the motion, `q ⊕ t v`).".into(),
        String::new(),
        "`C = Σ_k J_kᵀ (I_k J̇_k + B_k J_k)`, `B_k = ½ ((v_k ×*) I_k − I_k (v_k ×) + (I_k v_k) ×̄*)` (world".into(),
        "frame, `v_k = J_k v` body `k`'s spatial velocity, `I_k` its spatial inertia), as Pinocchio's".into(),
        "`computeCoriolisMatrix`. A floating base's body-frame twist and a ball joint's child-frame".into(),
        "rate are not rates of coordinates, so the Christoffel form `½ ∂B/∂v` would have the first".into(),
        "property but not the second. Evaluated with the composites `Σ_{k ⪰ d} I_k`, `Σ_{k ⪰ d} B_k`.".into(),
    ]
}

/// The kernel `inverse_dynamics_derivatives` alone, which is also what a closed mechanism's
/// cut tree gets (`cogdyn::closed::ClosedDerivatives` takes the chain rule through the loops at
/// run time).
pub fn inverse_dynamics_derivatives(g: &mut Graph, x: &Inputs) -> Kernel {
    let n = x.tau.len();
    let mut both = directional_jacobian(g, x.tau, x.q);
    both.extend(jacobian(g, x.tau, x.qd));
    let mut how = vec![
        "Forward-mode derivatives of the same expressions as `inverse_dynamics`, sharing its"
            .to_string(),
        "sines and kinematics; a coordinate reaches only the bodies it moves.".to_string(),
    ];
    if let Some(closed) = &x.closed_form {
        let (forward, spatial) = (ops(g, &both), ops(g, closed));
        let counts = format!(
            "(about {forward} operations by forward mode, {spatial} by world-frame spatial algebra:"
        );
        if cheaper(spatial, forward) {
            both.clone_from(closed);
            how = vec![
                "World-frame spatial algebra in closed form, the analytical structure of Pinocchio's".into(),
                "`computeRNEADerivatives` unrolled (`cogdyn-macros`' `spatial::rnea_derivatives`)".into(),
                format!("{counts} the closed form is emitted when it saves 12% or more)."),
            ];
        } else {
            how.push(format!(
                "{counts} the closed form is emitted when it saves 12% or more)."
            ));
        }
    }
    Kernel::new(
        "inverse_dynamics_derivatives",
        Args::QQdQdd,
        both,
        Shape::MatrixPair(n),
        vec![
            "`(∂τ/∂q, ∂τ/∂q̇)` of `inverse_dynamics` at `(q, q̇, q̈)`: entry `(i, k)` is `∂τ_i/∂q_k`"
                .into(),
            "(for a floating base, in the tangent space: along `q ⊕ δ e_k`, as Pinocchio's)".into(),
            "(`∂τ/∂q̈` is `mass_matrix`).".into(),
        ]
        .into_iter()
        .chain(how)
        .collect(),
    )
}

/// `∂b/∂θ` of the loop bias `b(θ, θ̇) = (d/dt Φ_θ) θ̇` at fixed `θ̇`, row-major (`L × N`): the
/// third derivatives of `Φ` that the closed-loop derivatives need (for `∂γ/∂θ`).
pub fn loop_bias_derivative(g: &mut Graph, bias: &[NodeId], q: &[NodeId]) -> Vec<NodeId> {
    jacobian(g, bias, q)
}

/// The doc lines of the generated `loop_bias_derivative`.
pub fn loop_bias_derivative_doc() -> Vec<String> {
    vec![
        "`∂b/∂θ` of `loop_bias` `b(θ, θ̇) = (d/dt Φ_θ) θ̇` at fixed `θ̇` (entry `(r, k)` is `∂b_r/∂θ_k`):".into(),
        "the third derivatives of `Φ` that the closed-loop derivatives need".into(),
        "(`cogdyn::closed::ClosedDerivatives`, through `∂γ/∂θ`).".into(),
    ]
}

/// `mass_matrix_inverse` and `forward_dynamics_derivatives` (real scalars: they solve and
/// branch), from the kernels above and `mass_matrix`, `mass_matrix_and_bias`,
/// `solve_mass_matrix`.
fn real_methods(b: &impl Backend, x: &Inputs) -> TokenStream {
    let n = x.tau.len();
    let vec_n = b.coordinates_type();
    let vec_q = b.configuration_type();
    let mat = quote!(::cogdyn::nalgebra::SMatrix<T, #n, #n>);
    let res = quote!(::core::result::Result);
    let err = quote!(::cogdyn::DynamicsError);
    let [inv, fdd, mm, hb, solve, idd] = [
        "mass_matrix_inverse",
        "forward_dynamics_derivatives",
        "mass_matrix",
        "mass_matrix_and_bias",
        "solve_mass_matrix",
        "inverse_dynamics_derivatives",
    ]
    .map(|f| b.fn_ident(f));
    let inverse_of = quote::format_ident!("__inverse_of_mass_matrix");
    let inverse = crate::emit::spd_inverse(n, x.nonzero, x.max_statements, &solve);
    quote! {
        /// `H(q)⁻¹`: one `Lᵀ D L` factorisation over `H`'s structure (as `solve_mass_matrix`),
        /// then one substitution per column, symmetrised (above the statement budget, one
        /// `solve_mass_matrix` per column).
        ///
        /// # Errors
        /// As `solve_mass_matrix`: `NotPositiveDefinite` for an `H` that is not (e.g. a
        /// non-finite `q`); `NonFinite` naming `"mass_matrix_inverse"` (index in column-major
        /// order) when the inverse overflows.
        #[inline]
        pub fn #inv(&self, q: &#vec_q) -> #res<#mat, #err> {
            let h = self.#mm(q);
            self.#inverse_of(&h)
        }

        #inverse

        /// `(∂q̈/∂q, ∂q̈/∂q̇, ∂q̈/∂τ = H⁻¹)` of `forward_dynamics` at `(q, q̇, τ)`: with
        /// `q̈ = FD(q, q̇, τ)`, differentiating `τ = ID(q, q̇, q̈)` gives
        /// `∂q̈/∂q = −H⁻¹ ∂ID/∂q` and `∂q̈/∂q̇ = −H⁻¹ ∂ID/∂q̇`, both evaluated at that `q̈`
        /// (`inverse_dynamics_derivatives`).
        ///
        /// # Errors
        /// As `forward_dynamics`: `NotPositiveDefinite` or `NonFinite`, which names
        /// `"mass_matrix_inverse"`, `"dqdd_dq"` or `"dqdd_dqd"` (index in column-major order)
        /// when one of the three overflows; never `Ok` with a non-finite entry.
        #[inline]
        pub fn #fdd(&self, q: &#vec_q, qd: &#vec_n, tau: &#vec_n) -> #res<(#mat, #mat, #mat), #err> {
            let (h, b) = self.#hb(q, qd);
            // One factorisation for all three: `q̈ = H⁻¹ (τ − B)` from the same `H⁻¹`.
            let minv = self.#inverse_of(&h)?;
            let rhs = tau - b;
            ::cogdyn::check_finite("tau", &rhs)?;
            let qdd = minv * rhs;
            ::cogdyn::check_finite("qdd", &qdd)?;
            let (dq, dqd) = self.#idd(q, qd, &qdd);
            let (a, v) = (-(minv * dq), -(minv * dqd));
            for (argument, m) in [("dqdd_dq", &a), ("dqdd_dqd", &v)] {
                if let Some(index) = m.iter().position(|x| !x.is_finite()) {
                    return Err(#err::NonFinite { argument, index });
                }
            }
            Ok((a, v, minv))
        }
    }
}

/// The kernels `regressor` (`τ = Y(q, q̇, q̈) π`, `N × P`) and `inertial_parameters` (`π`),
/// from the symbolic `Y` (row-major) and `π`; `layout` describes one link's parameters.
pub fn regressor_kernels(
    y: Vec<NodeId>,
    params: Vec<NodeId>,
    n: usize,
    layout: &str,
) -> [Kernel; 2] {
    let p = params.len();
    [
        Kernel::new(
            "regressor",
            Args::QQdQdd,
            y,
            Shape::Matrix(n, p),
            vec![
                "The joint-torque regressor: `inverse_dynamics(q, q̇, q̈) = regressor(q, q̇, q̈) · inertial_parameters()`.".into(),
                format!("`τ` is linear in each link's inertial parameters; columns per link in `LINK_NAMES` order, {layout}."),
                "Gravity and every other constant stay folded; column `p` is `τ` with parameter `p` at 1 and".into(),
                "all others at 0.".into(),
            ],
        ),
        Kernel::new(
            "inertial_parameters",
            Args::None,
            params,
            Shape::Vector(p),
            vec![
                format!("The inertial parameters `π` of the model, per link in `LINK_NAMES` order, {layout}."),
                "With `regressor`, `Y π = τ`.".into(),
            ],
        ),
    ]
}
