//! Emission of a spatial mechanism: the struct, its kernels and its `Mechanism` impl.
//!
//! Every kernel is straight-line code from [`crate::sym::emit`]: inputs bound to locals
//! (`q1`, `qd1`, `qdd1`, `p_<param>`, `w<frame>_<row>`), CSE'd temporaries, helper functions
//! above [`MAX_STMTS`] statements. No loops over links, no heap, generic over `T: Real`.

use proc_macro2::{Ident, Span, TokenStream};
use quote::quote;

use super::kin::{self, Symbolic, V3};
use super::model::{JointKind, Mechanism};
use crate::emit::{self, Args, Kernel, Shape, cost_line, doc_lines, matrix, vector};
use crate::sym::{self, EmitOptions, NodeId, OpCount};

/// Longest formula shown in a doc comment.
const MAX_DOC_FORMULA: usize = 160;

fn ident(name: &str) -> Ident {
    Ident::new(name, Span::call_site())
}

/// A Rust identifier from a URDF or DSL name: other characters become `_`.
pub fn sanitize(name: &str) -> String {
    let mut s: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if s.is_empty() || s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert(0, '_');
    }
    s
}

/// The field `inertial_parameters` and its default (the definition's values).
fn inertia_field(ri: &kin::RuntimeInertia) -> (TokenStream, TokenStream) {
    let p = 10 * ri.defaults.len();
    let values = ri.defaults.iter().flatten();
    (
        quote! {
            /// The inertial parameters `π` the kernels use (`#[cogdyn(inertial_parameters =
            /// runtime)]`): per link in `LINK_NAMES` order, `[m, m·cx, m·cy, m·cz, Ixx, Ixy, Iyy,
            /// Ixz, Iyz, Izz]` (Pinocchio's `Inertia::toDynamicParameters`): the mass, the first
            /// moment `m·c` and the inertia about the link frame's origin, in the link frame.
            /// Default: the definition's values. The dynamics is linear in `π` (with the
            /// derivatives, the default: `regressor(q, q̇, q̈) · π = inverse_dynamics(q, q̇, q̈)`, and
            /// `regressor_at` for closed loops); replace it with identified parameters (checked by
            /// `check_inertial_parameters`). A massless link (`m = 0`) must have `m·c = 0`, and
            /// `center_of_mass` and the centroidal quantities divide by the total mass: keep it
            /// positive.
            pub inertial_parameters: [T; #p],
        },
        quote!(inertial_parameters: [#(T::lit(#values)),*],),
    )
}

struct Body {
    body: TokenStream,
    outputs: Vec<TokenStream>,
    ops: OpCount,
}

struct Gen<'a> {
    m: &'a Mechanism,
    s: Symbolic,
    helpers: Vec<TokenStream>,
    costs: Vec<(String, OpCount)>,
    /// Wrench symbols per frame (6 each), created on demand.
    wrench_vars: Vec<[NodeId; 6]>,
    /// The number of inertial parameters, once the regressor kernels are emitted.
    regressor_params: Option<usize>,
    /// Real-scalar methods that keep their names in a closed mechanism (no `tree_` prefix).
    unprefixed: TokenStream,
}

impl Gen<'_> {
    fn kernel(&mut self, fn_name: &str, outputs: &[NodeId]) -> Body {
        let opts = EmitOptions {
            scalar: quote!(T),
            max_stmts: self.m.max_statements,
            helper_prefix: format!("__{fn_name}"),
            call_prefix: quote!(Self::),
        };
        let emitted = sym::emit(&self.s.g, outputs, &opts);
        let mut used = std::collections::HashSet::new();
        for &o in outputs {
            used.extend(self.s.g.free_vars(o));
        }
        let mut prologue = Vec::new();
        // With a floating base, `q` starts with its 7 entries and `qd`, `qdd` with its 6; the
        // other entries follow `Mechanism::layout`.
        if let Some(b) = &self.s.base {
            let q = b.pos.iter().chain(&b.quat).zip(kin::BASE_Q);
            let v = b.lin.iter().chain(&b.ang).zip(kin::BASE_V);
            let a = b.lin_dot.iter().chain(&b.ang_dot).zip(kin::BASE_A);
            for (arg, list) in [
                ("q", q.collect::<Vec<_>>()),
                ("qd", v.collect()),
                ("qdd", a.collect()),
            ] {
                for (k, (node, name)) in list.into_iter().enumerate() {
                    if used.contains(node) {
                        let (local, arg) = (ident(name), ident(arg));
                        prologue.push(quote!(let #local = #arg[#k];));
                    }
                }
            }
        }
        for &(dof, oq, ov) in &self.s.layout {
            let super::model::Dof::Spherical(b) = dof else {
                continue;
            };
            let sp = self.s.sph[b].as_ref().expect("a spherical joint's symbols");
            let nodes = sp.quat.iter().chain(&sp.w).chain(&sp.w_dot);
            for (m, (node, name)) in nodes.zip(&sp.names).enumerate() {
                let (arg, at) = match m {
                    0..4 => ("q", oq + m),
                    4..7 => ("qd", ov + m - 4),
                    _ => ("qdd", ov + m - 7),
                };
                if used.contains(node) {
                    let (local, arg) = (ident(name), ident(arg));
                    prologue.push(quote!(let #local = #arg[#at];));
                }
            }
        }
        for (k, c) in self.s.coords.iter().enumerate() {
            let names = kin::coord_names(k);
            let (oq, ov) = (self.s.coord_q[k], self.s.coord_v[k]);
            for ((node, arg, at), name) in [(c.q, "q", oq), (c.qd, "qd", ov), (c.qdd, "qdd", ov)]
                .into_iter()
                .zip(&names)
            {
                if used.contains(&node) {
                    let (local, arg) = (ident(name), ident(arg));
                    prologue.push(quote!(let #local = #arg[#at];));
                }
            }
        }
        for (p, param) in self.s.params.iter().zip(&self.m.params) {
            if used.contains(p) {
                let local = ident(&kin::param_local(&param.name));
                let field = crate::frontend::naming::field_ident(&param.name);
                prologue.push(quote!(let #local = self.#field;));
            }
        }
        if let Some(ri) = &self.s.runtime_inertia {
            let (vars, inv) = (&ri.vars, &ri.inv_mass);
            for (b, (pi, &inv_m)) in vars.iter().zip(inv).enumerate() {
                let (names, inv_name) = kin::inertia_param_names(b);
                for (p, (&node, name)) in pi.iter().zip(&names).enumerate() {
                    if used.contains(&node) {
                        let (local, at) = (ident(name), 10 * b + p);
                        prologue.push(quote!(let #local = self.inertial_parameters[#at];));
                    }
                }
                if used.contains(&inv_m) {
                    let (local, at) = (ident(&inv_name), 10 * b);
                    prologue.push(quote!(
                        let #local = ::cogdyn::SimdReal::recip_or_zero(self.inertial_parameters[#at]);
                    ));
                }
            }
        }
        for (f, vars) in self.wrench_vars.iter().enumerate() {
            for (r, v) in vars.iter().enumerate() {
                if used.contains(v) {
                    let local = ident(&format!("w{}_{r}", f + 1));
                    prologue.push(quote!(let #local = wrenches[#f][#r];));
                }
            }
        }
        let stmts = emitted.stmts;
        self.helpers.extend(emitted.helpers);
        self.costs.push((fn_name.to_string(), emitted.ops));
        Body {
            body: quote!(#(#prologue)* #(#stmts)*),
            outputs: emitted.outputs,
            ops: emitted.ops,
        }
    }

    fn formula(&self, e: NodeId) -> String {
        self.s
            .g
            .display_bounded(e, MAX_DOC_FORMULA)
            .unwrap_or_else(|| "(long expression)".to_string())
    }
}

/// Row-major 6 × N outputs of a Jacobian given as columns.
fn jac_rows(cols: &[[NodeId; 6]]) -> Vec<NodeId> {
    (0..6)
        .flat_map(|r| cols.iter().map(move |c| c[r]))
        .collect()
}

fn jac3_rows(cols: &[V3]) -> Vec<NodeId> {
    (0..3)
        .flat_map(|r| cols.iter().map(move |c| c[r]))
        .collect()
}

fn v6(a: &V3, b: &V3) -> [NodeId; 6] {
    [a[0], a[1], a[2], b[0], b[1], b[2]]
}

/// The loop kernels and the closed-mechanism specification of a spatial closed mechanism.
struct Closed {
    /// `loop_residual`, `loop_jacobian`, `loop_bias`.
    kernels: TokenStream,
    labels: Vec<String>,
    /// The `LOOP_ROWS` row of each entry of `loop_alignment`.
    flip_rows: Vec<usize>,
    /// The rank test, and every row's label before it dropped some.
    rank: crate::rank::Rank,
    all_labels: Vec<String>,
    dof: usize,
    independent: Vec<usize>,
    actuated: Vec<usize>,
}

/// Symbolic loop rows, mobility and the loop kernels (see [`kin::Symbolic::loops`]).
///
/// Degrees of freedom = tree coordinates − kept rows (rows that vanish identically, and rows
/// dependent on the others where the loops close, dropped); the independent coordinates are those named `independent` (exactly `DOF`), else the first `DOF`
/// actuated ones.
fn closed(g: &mut Gen) -> Result<Closed, syn::Error> {
    let m = g.m;
    let n = m.coordinates.len();
    let defaults: Vec<f64> = m.params.iter().map(|p| p.default).collect();
    let ls = g.s.loops(&m.loops, &defaults);
    let l = ls.rows.len();
    let last = m.loops.last().expect("closed mechanisms have loops");
    let s = |k: usize| if k == 1 { "" } else { "s" };
    if l >= n {
        // Immobile even with the redundant rows dropped: the count of every row says why.
        let l = l + ls.rank.dropped.len();
        return Err(syn::Error::new(
            last.span,
            format!(
                "the loops leave the mechanism immobile: {n} tree coordinate{} − {l} loop constraint row{} = {} degrees of freedom",
                s(n),
                s(l),
                if l > n {
                    format!("−{}", l - n)
                } else {
                    "0".to_string()
                }
            ),
        ));
    }
    let dof = n - l;
    let actuated: Vec<usize> = (0..n).filter(|&c| m.active[c]).collect();
    if !m.independent.is_empty() {
        let k = m.independent.len();
        if k != dof {
            let span = m.independent[dof.min(k - 1)].1;
            return Err(syn::Error::new(
                span,
                format!(
                    "the mechanism has {dof} degree{} of freedom ({n} tree coordinate{} − {l} loop constraint row{}) but {k} joint{} named `independent`; name exactly {dof}",
                    s(dof),
                    s(n),
                    s(l),
                    s(k)
                ),
            ));
        }
    } else if actuated.len() < dof {
        let have = match actuated.len() {
            0 => "no actuated joint".to_string(),
            k => format!("only {k} actuated joint{}", s(k)),
        };
        return Err(syn::Error::new(
            last.span,
            format!(
                "the mechanism has {dof} degree{} of freedom ({n} tree coordinate{} − {l} loop constraint row{}) but {have}; mark more joints `active`, or choose its coordinates with `independent` (for a passive or underactuated mechanism)",
                s(dof),
                s(n),
                s(l)
            ),
        ));
    }
    let independent = if m.independent.is_empty() {
        actuated[..dof].to_vec()
    } else {
        let mut chosen: Vec<usize> = m.independent.iter().map(|&(c, _)| c).collect();
        chosen.sort_unstable();
        chosen
    };
    let vec_n = quote!(::cogdyn::nalgebra::SVector<T, #n>);
    let mut kernels = TokenStream::new();
    let rows: Vec<NodeId> = ls.rows.iter().map(|r| r.1).collect();
    let k = g.kernel("loop_residual", &rows);
    let mut lines = vec![
        "Loop-closure residual `Φ(θ)` (zero when the loops are closed), parent minus child:"
            .to_string(),
        String::new(),
    ];
    for (r, (label, _)) in ls.rows.iter().enumerate() {
        lines.push(format!("- `Φ{}`: {label}", r + 1));
    }
    lines.extend([String::new(), cost_line(&k.ops)]);
    let doc = doc_lines(&lines);
    let (body, outs) = (&k.body, vector(&k.outputs));
    kernels.extend(quote! {
        #doc
        #[inline]
        #[allow(unused_variables)]
        pub fn loop_residual(&self, q: &#vec_n) -> ::cogdyn::nalgebra::SVector<T, #l> { #body #outs }
    });
    let flat: Vec<NodeId> = ls.jac.iter().flatten().copied().collect();
    let k = g.kernel("loop_jacobian", &flat);
    let doc = doc_lines(&[
        "Constraint Jacobian `Φ_θ = ∂Φ/∂θ`, rows as in `loop_residual`.".to_string(),
        String::new(),
        cost_line(&k.ops),
    ]);
    let (body, outs) = (&k.body, matrix(l, n, &k.outputs));
    kernels.extend(quote! {
        #doc
        #[inline]
        #[allow(unused_variables)]
        pub fn loop_jacobian(&self, q: &#vec_n) -> ::cogdyn::nalgebra::SMatrix<T, #l, #n> { #body #outs }
    });
    if !ls.dropped_rows.is_empty() {
        let k_rows = ls.dropped_rows.len();
        let k = g.kernel("loop_redundant_residual", &ls.dropped_rows);
        let mut lines = vec![
            "The loop rows dropped as redundant (`REDUNDANT_LOOP_ROWS`): they depend on the kept rows where".to_string(),
            "the loops close, so they vanish with them on that branch; `assemble` checks them".to_string(),
            "(`DynamicsError::RedundantRowNotClosed`).".to_string(),
            String::new(),
        ];
        for &r in &ls.rank.dropped {
            lines.push(format!("- {}", ls.all_labels[r]));
        }
        lines.extend([String::new(), cost_line(&k.ops)]);
        let doc = doc_lines(&lines);
        let (body, outs) = (&k.body, vector(&k.outputs));
        kernels.extend(quote! {
            #doc
            #[inline]
            #[allow(unused_variables)]
            pub fn loop_redundant_residual(&self, q: &#vec_n) -> ::cogdyn::nalgebra::SVector<T, #k_rows> { #body #outs }
        });
    }
    let k = g.kernel("loop_bias", &ls.bias);
    let doc = doc_lines(&[
        "`(d/dt Φ_θ) θ̇`: with it, `Φ̈ = Φ_θ θ̈ + (d/dt Φ_θ) θ̇ = 0` gives the dependent accelerations.".to_string(),
        String::new(),
        cost_line(&k.ops),
    ]);
    let (body, outs) = (&k.body, vector(&k.outputs));
    kernels.extend(quote! {
        #doc
        #[inline]
        #[allow(unused_variables)]
        pub fn loop_bias(&self, q: &#vec_n, qd: &#vec_n) -> ::cogdyn::nalgebra::SVector<T, #l> { #body #outs }
    });
    if m.derivatives {
        let qs: Vec<NodeId> = g.s.coords.iter().map(|c| c.q).collect();
        let flat = crate::derivatives::loop_bias_derivative(&mut g.s.g, &ls.bias, &qs);
        let k = g.kernel("loop_bias_derivative", &flat);
        let mut lines = crate::derivatives::loop_bias_derivative_doc();
        lines.extend([String::new(), cost_line(&k.ops)]);
        let doc = doc_lines(&lines);
        let (body, outs) = (&k.body, matrix(l, n, &k.outputs));
        kernels.extend(quote! {
            #doc
            #[inline]
            #[allow(unused_variables)]
            pub fn loop_bias_derivative(&self, q: &#vec_n, qd: &#vec_n) -> ::cogdyn::nalgebra::SMatrix<T, #l, #n> { #body #outs }
        });
    }
    if !ls.alignment.is_empty() {
        let values: Vec<NodeId> = ls.alignment.iter().map(|a| a.1).collect();
        let k = g.kernel("loop_alignment", &values);
        let mut lines = vec![
            "Orientation checks of the loop joints, each positive at a correct assembly:"
                .to_string(),
            String::new(),
        ];
        for (i, (row, _)) in ls.alignment.iter().enumerate() {
            lines.push(format!(
                "- `a{}`: loop of `{}`: `e_k·c_k`, the alignment of an axis of the parent's joint frame with the same axis of the child's",
                i + 1,
                ls.rows[*row].0
            ));
        }
        lines.extend([
            String::new(),
            "The twist rows of `loop_residual` also vanish with a slide's or weld's child frame \
             rotated by half a turn, where these are −1 or 0; the loop solve rejects such a root \
             (`DynamicsError::LoopFlipped`)."
                .to_string(),
            String::new(),
            cost_line(&k.ops),
        ]);
        let doc = doc_lines(&lines);
        let na = values.len();
        let (body, outs) = (&k.body, vector(&k.outputs));
        kernels.extend(quote! {
            #doc
            #[inline]
            #[allow(unused_variables)]
            pub fn loop_alignment(&self, q: &#vec_n) -> ::cogdyn::nalgebra::SVector<T, #na> { #body #outs }
        });
    }
    Ok(Closed {
        kernels,
        flip_rows: ls.alignment.iter().map(|a| a.0).collect(),
        labels: ls.rows.into_iter().map(|r| r.0).collect(),
        rank: ls.rank,
        all_labels: ls.all_labels,
        dof,
        independent,
        actuated,
    })
}

/// Renames the public methods `f` of `methods` to `tree_f`: their definitions (`fn f`) and
/// their calls (`.f(…)`). A closed mechanism's own API takes the unprefixed names.
fn prefix_methods<const K: usize>(methods: [TokenStream; K]) -> [TokenStream; K] {
    use proc_macro2::{Delimiter, Group, TokenTree};
    fn names(ts: &TokenStream, out: &mut std::collections::HashSet<String>) {
        let mut after_fn = false;
        for t in ts.clone() {
            match &t {
                TokenTree::Ident(i) if after_fn => {
                    out.insert(i.to_string());
                }
                TokenTree::Group(g) => names(&g.stream(), out),
                _ => {}
            }
            after_fn = matches!(&t, TokenTree::Ident(i) if i == "fn");
        }
    }
    fn rename(ts: TokenStream, set: &std::collections::HashSet<String>) -> TokenStream {
        let toks: Vec<TokenTree> = ts.into_iter().collect();
        let mut out = Vec::with_capacity(toks.len());
        for (k, t) in toks.iter().enumerate() {
            let prev = k.checked_sub(1).map(|p| &toks[p]);
            let next = toks.get(k + 1);
            match t {
                TokenTree::Ident(i) if set.contains(&i.to_string()) => {
                    let is_def = matches!(prev, Some(TokenTree::Ident(p)) if p == "fn");
                    let is_call = matches!(prev, Some(TokenTree::Punct(p)) if p.as_char() == '.')
                        && matches!(next, Some(TokenTree::Group(g)) if g.delimiter() == Delimiter::Parenthesis);
                    if is_def || is_call {
                        out.push(TokenTree::Ident(Ident::new(&format!("tree_{i}"), i.span())));
                    } else {
                        out.push(t.clone());
                    }
                }
                TokenTree::Group(g) => {
                    let mut ng = Group::new(g.delimiter(), rename(g.stream(), set));
                    ng.set_span(g.span());
                    out.push(TokenTree::Group(ng));
                }
                _ => out.push(t.clone()),
            }
        }
        out.into_iter().collect()
    }
    let mut set = std::collections::HashSet::new();
    for m in &methods {
        names(m, &mut set);
    }
    // Generated helpers (`__…`) keep their names.
    set.retain(|n| !n.starts_with("__"));
    methods.map(|m| rename(m, &set))
}

/// Generates the struct, its methods and `impl Mechanism`.
///
/// # Errors
/// A spanned error when loops leave the mechanism immobile or under-actuated.
impl emit::Backend for Gen<'_> {
    fn body(
        &mut self,
        fn_name: &str,
        outputs: &[NodeId],
    ) -> (TokenStream, Vec<TokenStream>, OpCount) {
        let k = self.kernel(fn_name, outputs);
        (k.body, k.outputs, k.ops)
    }

    fn fn_ident(&self, name: &str) -> Ident {
        ident(name)
    }

    fn coordinates_type(&self) -> TokenStream {
        let n = self.m.nv();
        quote!(::cogdyn::nalgebra::SVector<T, #n>)
    }

    fn configuration_type(&self) -> TokenStream {
        let n = self.m.nq();
        quote!(::cogdyn::nalgebra::SVector<T, #n>)
    }

    fn record_cost(&mut self, function: String, ops: OpCount) {
        self.costs.push((function, ops));
    }
}

/// Poses, COG Jacobians and `Ġθ̇` of every body, `H`, `τ`, `B` and `Gᵀb`.
fn motion_kernels(g: &mut Gen) -> Vec<Kernel> {
    let (m, n, nb) = (g.m, g.m.nv(), g.m.bodies.len());
    let per_body = |rows, cols| Shape::Array {
        count: nb,
        rows,
        cols,
    };
    let cogs: Vec<NodeId> = g.s.bodies.iter().flat_map(|b| b.cog).collect();
    let rots: Vec<NodeId> = (g.s.bodies.iter())
        .flat_map(|b| b.rot.iter().flatten().copied().collect::<Vec<_>>())
        .collect();
    let origins: Vec<NodeId> = g.s.bodies.iter().flat_map(|b| b.pos).collect();
    let mut jac_all = Vec::new();
    for i in 0..nb {
        let cols = g.s.cog_jacobian(i);
        jac_all.extend(jac_rows(&cols));
    }
    let mut jac_doc = vec![
        "COG Jacobians `G_i` (6 × DOF) of every body: rows `[ċ_i; ω_i]`, COG linear velocity then angular velocity, world frame. Column `k` is `[z_k × (c_i − p_k); z_k]` (revolute), `[z_k; 0]` (prismatic), zero unless joint `k` moves body `i`.".to_string(),
    ];
    // Small mechanisms show every entry, as the paper writes its `K_ij`.
    if n <= 3 && nb <= 3 {
        let header: Vec<String> = (0..n).map(|c| format!("∂/∂θ{}", c + 1)).collect();
        for (i, b) in m.bodies.iter().enumerate() {
            jac_doc.push(String::new());
            jac_doc.push(format!("`G_{}` of body `{}`:", i + 1, b.name));
            jac_doc.push(String::new());
            jac_doc.push(format!("| | {} |", header.join(" | ")));
            jac_doc.push(format!("|---|{}", "---|".repeat(n)));
            for (r, label) in ["ċx", "ċy", "ċz", "ωx", "ωy", "ωz"].iter().enumerate() {
                let cells: Vec<String> = (0..n)
                    .map(|c| format!("`{}`", g.formula(jac_all[i * 6 * n + r * n + c])))
                    .collect();
                jac_doc.push(format!("| {label} | {} |", cells.join(" | ")));
            }
        }
    }
    let mo = g.s.motion(true, false, false);
    let biases: Vec<NodeId> = (0..nb)
        .flat_map(|i| v6(&mo.acc_cog[i], &mo.omega_dot[i]))
        .collect();
    let upper = g.s.mass_matrix_upper();
    let full = emit::upper_triangle(n, &upper, g.s.g.zero());
    let mut h_doc = vec![
        "Mass matrix `H(θ) = Σ_i G_iᵀ M_i G_i`, `M_i = diag(m_i 1, R_i I_i R_iᵀ)`, symmetric positive definite.".to_string(),
        String::new(),
        "Computed from composite inertias in link frames: `I_l^c`, the inertia of everything distal to joint `l` about body `l`'s origin, summed child to parent (with `h_R = ᵖR h`: `h' = h_R + m r`, `Ī' = ᵖR Ī ᵖRᵀ + m (|r|² 1 − r rᵀ) + 2 (r·h_R) 1 − h_R rᵀ − r h_Rᵀ`, after the same shift by the slide `θ e_z` for a prismatic joint); `F = I_l^c S_l` carried back to the root, `H_kl = S_kᵀ F`, with `S = [e_z; 0]` (revolute) or `[0; e_z]` (prismatic) in frames whose `z` is the joint axis. The root joint's angle does not enter `H`.".to_string(),
    ];
    if n <= 3 {
        h_doc.push(String::new());
    }
    for &((r, c), e) in &upper {
        if n <= 3 {
            h_doc.push(format!("- `H{}{} = {}`", r + 1, c + 1, g.formula(e)));
        }
    }
    let kernel = Kernel::new;
    let tau = g.s.rnea(true, true, true, &[]);
    let bias = g.s.rnea(true, false, true, &[]);
    let grav = g.s.rnea(false, false, true, &[]);
    vec![
        kernel("cog_positions", Args::Q, cogs, per_body(3, 1), vec!["World COG positions `c_i = p_i + R_i·com_i` of every body, `LINK_NAMES` order.".into()]),
        kernel("link_rotations", Args::Q, rots, per_body(3, 3), vec!["World rotations `R_i` of every body frame (`x_world = R_i x_body + p_i`).".into()]),
        kernel("link_origins", Args::Q, origins, per_body(3, 1), vec!["World origins `p_i` of every body frame (the joint frames of revolute joints).".into()]),
        kernel("cog_jacobians", Args::Q, jac_all, per_body(6, n), jac_doc),
        kernel(
            "cog_acceleration_biases",
            Args::QQd,
            biases,
            per_body(6, 1),
            vec![
                "`Ġ_i θ̇` of every body: `[c̈_i; ω̇_i]` at `θ̈ = 0` without gravity, by the recursive".into(),
                "velocity-product terms `ω̇_p × r + ω_p × (ω_p × r)`, `ω_p × z_i θ̇_i`, ….".into(),
            ],
        ),
        kernel("mass_matrix", Args::Q, full, Shape::Symmetric(n), h_doc),
        kernel(
            "inverse_dynamics",
            Args::QQdQdd,
            tau,
            Shape::Coordinates,
            vec![
                "Inverse dynamics `τ = H θ̈ + B = Σ_i G_iᵀ F_i`, `F_i = [m_i (c̈_i − g); I_w ω̇_i + ω_i × I_w ω_i]` (no `H`).".into(),
                String::new(),
                "Computed by the Newton–Euler recursion in link frames whose `z` is the joint axis (`ᵖR_i = E_i R_z(θ_i)`, constant inertias): parent-first `ω_i = ᵖR_iᵀ ω_p + e_z θ̇_i`, `ω̇_i = ᵖR_iᵀ ω̇_p + e_z θ̈_i + (ᵖR_iᵀ ω_p) × e_z θ̇_i`, `a_i = ᵖR_iᵀ (a_p + ω̇_p × r_i + ω_p × (ω_p × r_i))` from `a_ground = −g`; per body `f_i = m_i a_i + ω̇_i × h_i + ω_i × (ω_i × h_i)`, `n_i = Ī_i ω̇_i + ω_i × Ī_i ω_i + h_i × a_i` (`h = m c`, `Ī` about the origin); child to parent `f_p += ᵖR_i f_i`, `n_p += ᵖR_i n_i + r_i × ᵖR_i f_i`; `τ_i = e_z · n_i` (revolute) or `e_z · f_i` (prismatic).".into(),
            ],
        ),
        kernel(
            "bias",
            Args::QQd,
            bias,
            Shape::Coordinates,
            vec!["Bias `B(θ, θ̇) = Gᵀ(M Ġ θ̇ + b)`: `τ` at `θ̈ = 0` (Coriolis, centrifugal, gyroscopic `ω × Iω` and gravity).".into()],
        ),
        kernel(
            "gravity_torques",
            Args::Q,
            grav,
            Shape::Coordinates,
            vec!["Gravity torques `Gᵀ b = ∂V/∂θ`: the torques that hold the mechanism still.".into()],
        ),
    ]
}

pub fn generate(m: &Mechanism) -> Result<TokenStream, syn::Error> {
    let s = Symbolic::build(m);
    let mut g = Gen {
        m,
        s,
        helpers: Vec::new(),
        costs: Vec::new(),
        wrench_vars: Vec::new(),
        regressor_params: None,
        unprefixed: TokenStream::new(),
    };
    let n = m.nv();
    let nb = m.bodies.len();
    let nf = m.frames.len();
    let vec_n = quote!(::cogdyn::nalgebra::SVector<T, #n>);
    let nq = m.nq();
    let vec_q = quote!(::cogdyn::nalgebra::SVector<T, #nq>);
    let v6t = quote!(::cogdyn::nalgebra::Vector6<T>);
    let mut methods = TokenStream::new();

    let kernels = motion_kernels(&mut g);
    let upper = emit::outputs_of(&kernels, "mass_matrix");
    let bias = emit::outputs_of(&kernels, "bias");
    let tau = emit::outputs_of(&kernels, "inverse_dynamics");
    let grav = emit::outputs_of(&kernels, "gravity_torques");
    for k in kernels {
        methods.extend(emit::method(&mut g, k));
    }
    let mut nonzero = emit::nonzero_upper(&g.s.g, n, &upper);
    if m.floating() {
        // The base's 6 × 6 block has structural zeros (`m 1`, `[h]×`), but it is eliminated as
        // a dense chain: the pattern is then a tree's (the base's six coordinates in a row, the
        // joints below), and the solve stays the tree's (`solve_spd_tree` above the budget,
        // instead of the dense `solve_spd`).
        // Every joint hangs below the base, so its column is taken as full in the base rows too.
        for c in 0..n {
            for r in 0..=c.min(5) {
                if !nonzero.contains(&(r, c)) {
                    nonzero.push((r, c));
                }
            }
        }
        nonzero.sort_unstable();
    }
    let (one_pass, mut real_methods) =
        emit::forward_dynamics(&mut g, n, upper, &nonzero, bias.clone(), m.max_statements);
    methods.extend(one_pass);
    if m.loops.is_empty() && m.derivatives {
        let q = g.s.tangent_directions();
        let qd = g.s.velocity_symbols();
        let (dq, dqd) = g.s.rnea_derivatives_spatial();
        let closed: Vec<NodeId> = dq.into_iter().chain(dqd).collect();
        let inputs = crate::derivatives::Inputs {
            tau: &tau,
            bias: &bias,
            grav: &grav,
            q: &q,
            qd: &qd,
            coriolis: !m.manifold(),
            closed_form: Some(closed),
            coriolis_closed_form: (!m.manifold()).then(|| g.s.coriolis_spatial()),
            nonzero: &nonzero,
            max_statements: m.max_statements,
        };
        let (kernels, real) = crate::derivatives::emit(&mut g, |g| &mut g.s.g, &inputs);
        methods.extend(kernels);
        real_methods.extend(real);
        if m.manifold() {
            // Body-frame twists and child-frame rates are not rates of coordinates: the
            // spatial-algebra form, not `½ ∂B/∂v`.
            let c = g.s.coriolis_spatial();
            let k = crate::emit::Kernel::new(
                "coriolis_matrix",
                crate::emit::Args::QQd,
                c,
                crate::emit::Shape::Matrix(n, n),
                crate::derivatives::coriolis_doc(true),
            );
            methods.extend(emit::method(&mut g, k));
        }
    } else if m.derivatives {
        // The cut tree's `∂τ/∂q, ∂τ/∂q̇` (renamed `tree_…` below); the closed mechanism's
        // derivatives are `cogdyn::closed::ClosedDerivatives`'s chain rule through the loops.
        let q = g.s.tangent_directions();
        let qd = g.s.velocity_symbols();
        let (dq, dqd) = g.s.rnea_derivatives_spatial();
        let closed: Vec<NodeId> = dq.into_iter().chain(dqd).collect();
        let inputs = crate::derivatives::Inputs {
            tau: &tau,
            bias: &bias,
            grav: &grav,
            q: &q,
            qd: &qd,
            coriolis: false,
            closed_form: Some(closed),
            coriolis_closed_form: None,
            nonzero: &nonzero,
            max_statements: m.max_statements,
        };
        let k = crate::derivatives::inverse_dynamics_derivatives(&mut g.s.g, &inputs);
        methods.extend(emit::method(&mut g, k));
    }
    // The regressor of a cut tree too (`tree_regressor`): the closed mechanism's is `Eᵀ Y_tree`.
    // With runtime inertial parameters, `inertial_parameters()` reads the field (generated
    // without the regressor too).
    if m.derivatives || m.runtime_inertia {
        let y = if m.derivatives {
            let columns = g.s.regressor_local();
            let columns: Vec<Vec<NodeId>> = columns.iter().map(|c| g.s.contract(c)).collect();
            (0..n)
                .flat_map(|r| columns.iter().map(move |c| c[r]))
                .collect()
        } else {
            Vec::new()
        };
        let params: Vec<NodeId> = g.s.local.iter().flat_map(|b| b.params).collect();
        g.regressor_params = Some(params.len());
        let layout = "`[m, m·cx, m·cy, m·cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]` (Pinocchio's `Inertia::toDynamicParameters`): mass, first moment `m·c` and the inertia about the link frame's origin, in the link frame";
        let [regressor, pi] = crate::derivatives::regressor_kernels(y, params, n, layout);
        if m.derivatives {
            methods.extend(emit::method(&mut g, regressor));
        }
        methods.extend(emit::method(&mut g, pi));
    }
    if m.runtime_inertia {
        // Not a kernel: kept out of the `tree_` renaming of a closed mechanism.
        g.unprefixed.extend(quote! {
            /// Whether `self.inertial_parameters` describe physical bodies: every entry finite,
            /// and each link's pseudo-inertia `[[½ tr(I)·1 − I, m·c], [(m·c)ᵀ, m]]` positive
            /// semidefinite (so `m ≥ 0`, `m·c = 0` when `m = 0`, and the principal moments obey
            /// the triangle inequalities). Identified parameters can fail this; the kernels do
            /// not check it.
            ///
            /// # Errors
            /// [`NonFinite`](::cogdyn::DynamicsError::NonFinite) naming `"inertial_parameters"`,
            /// or [`NonPhysicalInertia`](::cogdyn::DynamicsError::NonPhysicalInertia) with the
            /// link's index in `LINK_NAMES`.
            pub fn check_inertial_parameters(&self) -> ::core::result::Result<(), ::cogdyn::DynamicsError> {
                ::cogdyn::inertial::check_parameters(&self.inertial_parameters)
            }
        });
    }

    let (ke, pe) = (g.s.kinetic_energy(), g.s.potential_energy());
    for k in [
        Kernel {
            name: "kinetic_energy".into(),
            args: Args::QQd,
            outputs: vec![ke],
            shape: Shape::Scalar,
            doc: vec![
                "Kinetic energy `T = ½ Σ_i (m_i |ċ_i|² + ω_iᵀ R_i I_i R_iᵀ ω_i) = ½ θ̇ᵀ H θ̇`."
                    .into(),
            ],
        },
        Kernel {
            name: "potential_energy".into(),
            args: Args::Q,
            outputs: vec![pe],
            shape: Shape::Scalar,
            doc: vec![
                "Potential energy of gravity `V = −Σ_i m_i g · c_i` (zero at the world origin)."
                    .into(),
            ],
        },
    ] {
        methods.extend(emit::method(&mut g, k));
    }

    // Centre of mass and centroidal momentum.
    let (com, jcom, ag) = g.s.centroidal();
    let hg = g.s.centroidal_momentum(&com).to_vec();
    for k in [
        Kernel::new(
            "center_of_mass",
            Args::Q,
            com.to_vec(),
            Shape::Vector(3),
            vec!["Centre of mass of the whole mechanism, `c = Σ_i m_i c_i / Σ_i m_i` (world frame).".into()],
        ),
        Kernel::new(
            "center_of_mass_jacobian",
            Args::Q,
            jac3_rows(&jcom),
            Shape::Matrix(3, n),
            vec!["Jacobian of the centre of mass (3 × DOF), `ċ = J_c v`, `J_c = Σ_i m_i G_i,lin / Σ_i m_i`.".into()],
        ),
        Kernel::new(
            "centroidal_momentum_matrix",
            Args::Q,
            jac_rows(&ag),
            Shape::Matrix(6, n),
            vec![
                "Centroidal momentum matrix `A_g` (6 × DOF): `h_g = A_g v`, linear momentum then angular momentum about the centre of mass, world axes.".into(),
                String::new(),
                "`A_g = Σ_i [m_i G_i,lin; m_i (c_i − c) × G_i,lin + R_i I_i R_iᵀ G_i,ang]`.".into(),
            ],
        ),
        Kernel::new(
            "centroidal_momentum",
            Args::QQd,
            hg,
            Shape::Vector(6),
            vec!["Centroidal momentum `h_g = A_g v = [m ċ; Σ_i m_i (c_i − c) × ċ_i + R_i I_i R_iᵀ ω_i]` (world axes, about the centre of mass), from the bodies' velocities (not through `A_g`). Without external forces and gravity it is constant along a motion.".into()],
        ),
    ] {
        methods.extend(emit::method(&mut g, k));
    }

    // Named frames.
    let mo_bias = g.s.motion(true, false, false);
    let mut externals: Vec<(V3, V3)> = vec![([g.s.g.zero(); 3], [g.s.g.zero(); 3]); nb];
    for (fi, frame) in m.frames.iter().enumerate() {
        let fname = sanitize(&frame.name);
        let on = frame.body.map_or("the ground".to_string(), |b| {
            format!("body `{}`", m.bodies[b].name)
        });
        let (pos, rot) = g.s.frame_pose(frame.body, &frame.placement);
        let cols = g.s.frame_jacobian(frame.body, &frame.placement);
        let bias = g.s.frame_bias(frame.body, &frame.placement, &mo_bias);
        // The same velocities in the frame's own axes: blockdiag(Rᵀ, Rᵀ) J.
        let local_cols: Vec<[NodeId; 6]> = cols
            .iter()
            .map(|c| {
                let l = g.s.mat_tr_vec(&rot, &[c[0], c[1], c[2]]);
                let a = g.s.mat_tr_vec(&rot, &[c[3], c[4], c[5]]);
                v6(&l, &a)
            })
            .collect();
        let fr = &frame.name;
        for k in [
            Kernel {
                name: format!("frame_position_{fname}"),
                args: Args::Q,
                outputs: pos.to_vec(),
                shape: Shape::Vector(3),
                doc: vec![format!("World position of frame `{fr}` (on {on}).")],
            },
            Kernel {
                name: format!("frame_rotation_{fname}"),
                args: Args::Q,
                outputs: rot.iter().flatten().copied().collect(),
                shape: Shape::Matrix(3, 3),
                doc: vec![format!("World rotation of frame `{fr}` (on {on}).")],
            },
            Kernel {
                name: format!("frame_jacobian_{fname}"),
                args: Args::Q,
                outputs: jac_rows(&cols),
                shape: Shape::Matrix(6, n),
                doc: vec![format!(
                    "Jacobian `J` (6 × DOF) of frame `{fr}` (on {on}): `[ṗ; ω] = J θ̇`, linear velocity of the frame origin then angular velocity, world frame."
                )],
            },
            Kernel {
                name: format!("frame_jacobian_local_{fname}"),
                args: Args::Q,
                outputs: jac_rows(&local_cols),
                shape: Shape::Matrix(6, n),
                doc: vec![format!(
                    "Jacobian of frame `{fr}` in its own axes (Pinocchio's `LOCAL`): `[Rᵀ ṗ; Rᵀ ω] = J_local θ̇`, `J_local = diag(Rᵀ, Rᵀ) J` with `R` its world rotation."
                )],
            },
            Kernel {
                name: format!("frame_acceleration_bias_{fname}"),
                args: Args::QQd,
                outputs: bias.to_vec(),
                shape: Shape::Vector(6),
                doc: vec![format!(
                    "`J̇ θ̇` of frame `{fr}`: `[p̈; ω̇] = J θ̈ + J̇ θ̇` (world frame)."
                )],
            },
        ] {
            methods.extend(emit::method(&mut g, k));
        }
        // The wrench of this frame, moved to its body origin: force f, moment n + r × f.
        let vars: [NodeId; 6] = std::array::from_fn(|r| {
            let name = format!("w{}_{r}", fi + 1);
            let disp = format!("f_{}{}", fname, ["x", "y", "z", "nx", "ny", "nz"][r]);
            g.s.g.var(&name, &disp, None)
        });
        g.wrench_vars.push(vars);
        if let Some(b) = frame.body {
            let r = g.s.frame_offset(b, &frame.placement);
            let fv = [vars[0], vars[1], vars[2]];
            let nv = [vars[3], vars[4], vars[5]];
            let rf = g.s.cross(&r, &fv);
            let nb_ = g.s.vadd(&nv, &rf);
            let (ef, en) = externals[b];
            externals[b] = (g.s.vadd(&ef, &fv), g.s.vadd(&en, &nb_));
        }
    }
    if nf > 0 {
        let tau = g.s.rnea(true, true, true, &externals);
        let k = g.kernel("inverse_dynamics_with_wrenches", &tau);
        let (body, outs, doc) = (&k.body, vector(&k.outputs), cost_line(&k.ops));
        methods.extend(quote! {
            /// Inverse dynamics with external wrenches, `τ = H θ̈ + B + Σ_f J_fᵀ w_f` (the paper's
            /// eq. 19), one `w_f = [force; moment about the frame origin]` (world frame) per
            /// named frame in `FRAME_NAMES` order.
            ///
            /// Sign: `w_f` is the wrench the mechanism exerts **on the environment** at the frame
            /// (what a force sensor there reads as load); the environment pushes back with
            /// `−w_f`, so the actuators must supply `+Jᵀ w_f` on top of `H θ̈ + B`.
            ///
            #[doc = #doc]
            #[inline]
            #[allow(unused_variables)]
            pub fn inverse_dynamics_with_wrenches(&self, q: &#vec_q, qd: &#vec_n, qdd: &#vec_n, wrenches: &[#v6t; #nf]) -> #vec_n { #body #outs }
        });
    }

    let closed = if m.loops.is_empty() {
        None
    } else {
        Some(closed(&mut g)?)
    };
    if let Some(fault) = g.s.g.fault() {
        return Err(crate::codegen::fold_error(fault, m.name_span));
    }
    Ok(assemble(&g, methods, real_methods, closed))
}

fn struct_docs(g: &Gen) -> Vec<String> {
    let m = g.m;
    let mut lines = Vec::new();
    if !m.attrs.is_empty() {
        lines.push(String::new());
    }
    let n_sph = m
        .joints
        .iter()
        .filter(|j| j.kind == JointKind::Spherical)
        .count();
    let coordinates = if m.manifold() {
        format!(
            "{}{} joint coordinates{} (`NV = {}` velocities, `NQ = {}` configuration entries)",
            if m.floating() {
                "a floating base and "
            } else {
                ""
            },
            m.coordinates.len(),
            match n_sph {
                0 => String::new(),
                1 => " and a spherical joint".to_string(),
                k => format!(" and {k} spherical joints"),
            },
            m.nv(),
            m.nq()
        )
    } else {
        format!("{} coordinates", m.coordinates.len())
    };
    lines.push(format!(
        "Spatial mechanism generated by `cog_mechanism!`: {coordinates}, {} moving bodies, {} named frames.",
        m.bodies.len(),
        m.frames.len()
    ));
    lines.extend(m.provenance.iter().cloned());
    if m.floating() {
        lines.extend([
            String::new(),
            format!(
                "Floating base `{}`: a free-flyer with Pinocchio's conventions. The configuration `q` has `NQ = {}` entries, `[x, y, z, qx, qy, qz, qw, θ…]` (base position in the world, unit quaternion with the scalar last, then `JOINT_NAMES`); velocities, accelerations and forces have `NV = {}`, `[v; ω; θ̇…]` with the base's linear velocity (of its origin) and angular velocity in the base frame. `τ` rows 0–5 are the wrench on the base (force, then moment about its origin), base frame. The rotation is read from the quaternion without normalising it: keep it unit (`FloatingMechanism::forward_dynamics_checked` rejects one that is not, `FloatingMechanism::normalize` makes every quaternion of `q` so).{}",
                m.bodies[0].name,
                m.nq(),
                m.nv(),
                if n_sph > 0 {
                    " With spherical joints, their quaternions sit in `q` and their angular velocities in `v` among the joint entries, in body order (below)."
                } else {
                    ""
                }
            ),
        ]);
    }
    if n_sph > 0 {
        let entries: Vec<String> = (m.layout().iter())
            .filter_map(|&(d, q, v)| match d {
                super::model::Dof::Spherical(b) => Some(format!(
                    "`{}`: `q[{q}..{}]`, `v[{v}..{}]`",
                    m.joints[b].name,
                    q + 4,
                    v + 3
                )),
                _ => None,
            })
            .collect();
        lines.extend([
            String::new(),
            format!(
                "Spherical joints (Pinocchio's `JointModelSpherical`): each has a unit quaternion `[qx, qy, qz, qw]` (scalar last) in `q`, the child frame's rotation in the joint frame, and in `v` (and `τ`) the child's angular velocity relative to the parent (the moment transmitted by the joint) in the child frame: {}. `CONFIGURATION` lists every quaternion of `q`; `FloatingMechanism::integrate`, `difference`, `normalize` and the integrators of `cogdyn::floating` follow it. The rotation is read from the quaternion without normalising it: keep it unit (the `*_checked` methods reject one that is not).",
                entries.join("; ")
            ),
        ]);
    }
    if !m.loops.is_empty() {
        let names: Vec<String> = m.loops.iter().map(|l| format!("`{}`", l.name)).collect();
        lines.extend([
            String::new(),
            format!(
                "Closed by the loop joint(s) {}: the `tree_*` kernels are the cut tree's (every coordinate above); the loops are closed at run time (`solve`, `assemble`) and the closed mechanism's API is in the independent coordinates `COORDINATE_NAMES`.",
                names.join(", ")
            ),
        ]);
    }
    lines.extend([
        String::new(),
        "| body | joint | kind | parent → body | axis (joint frame) | joint value |".to_string(),
        "|---|---|---|---|---|---|".to_string(),
    ]);
    for (k, j) in m.joints.iter().enumerate() {
        let parent = j.parent.map_or("ground", |p| m.bodies[p].name.as_str());
        let kind = match j.kind {
            JointKind::Revolute => "revolute",
            JointKind::Prismatic => "prismatic",
            JointKind::Free => "free (floating base)",
            JointKind::Spherical => "spherical",
        };
        let coordinate = format!("θ{}", j.coordinate + 1);
        let value = if j.kind == JointKind::Free {
            "`q[0..7]` = position, quaternion `[qx, qy, qz, qw]`; `v[0..6]` = `[v; ω]`, base frame"
                .to_string()
        } else if j.kind == JointKind::Spherical {
            let (q, v) = (g.s.layout.iter())
                .find(|(d, _, _)| *d == super::model::Dof::Spherical(k))
                .map(|&(_, q, v)| (q, v))
                .expect("in the layout");
            format!(
                "`q[{q}..{}]` = quaternion `[qx, qy, qz, qw]`; `v[{v}..{}]` = `ω`, child frame",
                q + 4,
                v + 3
            )
        } else if j.multiplier == 1.0 && j.offset == 0.0 {
            coordinate
        } else {
            format!("{}·{coordinate} + {} (mimic)", j.multiplier, j.offset)
        };
        let axis = if matches!(j.kind, JointKind::Free | JointKind::Spherical) {
            "—".to_string()
        } else {
            format!("{:?}", j.axis)
        };
        lines.push(format!(
            "| {} | `{}` | {kind} | `{parent}` → `{}` | {axis} | {value} |",
            k + 1,
            j.name,
            m.bodies[k].name,
        ));
    }
    lines.extend([
        String::new(),
        "Structure of `G` (`■`: a column that can be nonzero; rows are bodies):".to_string(),
        String::new(),
        "```text".to_string(),
    ]);
    for (i, b) in m.bodies.iter().enumerate() {
        let row: String = (0..m.nv())
            .map(|k| if g.s.moves(i, k) { "■ " } else { "· " })
            .collect();
        lines.push(format!("{row} {}", b.name));
    }
    lines.push("```".to_string());
    lines
}

/// `impl FloatingMechanism` of a tree whose `q` has quaternions: the kernels themselves.
fn floating_mechanism_impl(name: &Ident, nq: usize, nv: usize) -> TokenStream {
    let q = quote!(::cogdyn::nalgebra::SVector<T, #nq>);
    let v = quote!(::cogdyn::nalgebra::SVector<T, #nv>);
    quote! {
        impl<T: ::cogdyn::Real> ::cogdyn::FloatingMechanism<T, #nq, #nv> for #name<T> {
            const VELOCITY_NAMES: [&'static str; #nv] = Self::VELOCITY_NAMES;
            const CONFIGURATION: &'static [::cogdyn::floating::QuaternionJoint] = &Self::CONFIGURATION;
            #[inline]
            fn mass_matrix(&self, q: &#q) -> ::cogdyn::nalgebra::SMatrix<T, #nv, #nv> {
                #name::mass_matrix(self, q)
            }
            #[inline]
            fn bias(&self, q: &#q, v: &#v) -> #v {
                #name::bias(self, q, v)
            }
            #[inline]
            fn gravity_torques(&self, q: &#q) -> #v {
                #name::gravity_torques(self, q)
            }
            #[inline]
            fn inverse_dynamics(&self, q: &#q, v: &#v, a: &#v) -> #v {
                #name::inverse_dynamics(self, q, v, a)
            }
            #[inline]
            fn forward_dynamics(&self, q: &#q, v: &#v, tau: &#v) -> ::core::result::Result<#v, ::cogdyn::DynamicsError> {
                #name::forward_dynamics(self, q, v, tau)
            }
            #[inline]
            fn kinetic_energy(&self, q: &#q, v: &#v) -> T {
                #name::kinetic_energy(self, q, v)
            }
            #[inline]
            fn potential_energy(&self, q: &#q) -> T {
                #name::potential_energy(self, q)
            }
        }
    }
}

fn assemble(
    g: &Gen,
    methods: TokenStream,
    real_methods: TokenStream,
    closed: Option<Closed>,
) -> TokenStream {
    let m = g.m;
    let name = crate::frontend::naming::user_ident(&m.name);
    let vis = &m.vis;
    let attrs = &m.attrs;
    let n = m.coordinates.len();
    let nv = m.nv();
    let nb = m.bodies.len();
    let nf = m.frames.len();
    let shell = emit::shell(emit::Shell {
        attrs,
        doc: doc_lines(&{
            let mut lines = struct_docs(g);
            if let Some(c) = &closed {
                let l = c.labels.len();
                lines.extend([
                    String::new(),
                    format!(
                        "Mobility: {n} tree coordinates − {l} independent loop row{} = {} degree{} of freedom. The rows are taken along the loop joints' frames (which move with the loop), and rows that vanish identically there (value and gradient below 1e-12 of the mechanism's scale at three pseudo-random configurations) are dropped: kept {}.",
                        if l == 1 { "" } else { "s" },
                        c.dof,
                        if c.dof == 1 { "" } else { "s" },
                        c.labels.iter().map(|x| format!("`{x}`")).collect::<Vec<_>>().join(", ")
                    ),
                    String::new(),
                    crate::rank::doc_sentence(&c.rank, &c.all_labels),
                ]);
            }
            lines
        }),
        vis,
        name: &name,
        params: &m.params,
        extra: closed
            .as_ref()
            .map(|c| crate::codegen::closed_fields(n, c.actuated.len()))
            .into_iter()
            .chain(g.s.runtime_inertia.as_ref().map(inertia_field))
            .collect(),
        closed: closed.is_some(),
    });
    let joint_names = m.coordinates.iter().map(String::as_str);
    let body_joints = m.joints.iter().map(|j| j.name.as_str());
    let link_names = m.bodies.iter().map(|b| b.name.as_str());
    let frame_names = m.frames.iter().map(|f| f.name.as_str());
    let structure = (0..nb).map(|i| {
        let row = (0..nv).map(|k| g.s.moves(i, k));
        quote!([#(#row),*])
    });
    let parents = m.joints.iter().map(|j| match j.parent {
        Some(p) => quote!(::core::option::Option::Some(#p)),
        None => quote!(::core::option::Option::None),
    });
    let prismatic = m.joints.iter().map(|j| j.kind == JointKind::Prismatic);
    let costs = emit::cost_table(&g.costs);
    let unprefixed = &g.unprefixed;
    let helpers = &g.helpers;
    let include = m.source_file.as_ref().map(|path| {
        quote! {
            // Rebuild when the URDF file changes.
            const _: &[u8] = include_bytes!(#path);
        }
    });
    let (methods, real_methods, dof_items, mechanism_impl) = match closed {
        None if m.manifold() => {
            let nq = m.nq();
            let mut names: Vec<String> = Vec::new();
            let mut config = Vec::new();
            for &(dof, q, v) in &m.layout() {
                use super::model::Dof;
                match dof {
                    Dof::Free => {
                        names.extend(kin::BASE_VELOCITY_NAMES.iter().map(|s| s.to_string()));
                        config.push(quote!(::cogdyn::floating::QuaternionJoint {
                            kind: ::cogdyn::floating::QuaternionKind::FreeFlyer, q: #q, v: #v,
                        }));
                    }
                    Dof::Scalar(c) => names.push(m.coordinates[c].clone()),
                    Dof::Spherical(b) => {
                        let j = &m.joints[b].name;
                        names.extend(["wx", "wy", "wz"].map(|a| format!("{j}_{a}")));
                        config.push(quote!(::cogdyn::floating::QuaternionJoint {
                            kind: ::cogdyn::floating::QuaternionKind::Spherical, q: #q, v: #v,
                        }));
                    }
                }
            }
            let nc = config.len();
            let (dof_doc, nq_doc) = if m.floating() {
                (
                    "Velocity coordinates `v`: the floating base's six (`[v; ω]`, base frame), then one per coordinate joint (`JOINT_NAMES`) and three per spherical joint (`VELOCITY_NAMES`). The length of `qd`, `qdd`, `tau`.",
                    "Configuration entries (Pinocchio's `nq`): `[x, y, z, qx, qy, qz, qw]` of the base (position, unit quaternion with the scalar last), then one per coordinate joint and four per spherical joint (`CONFIGURATION`).",
                )
            } else {
                (
                    "Velocity coordinates `v`: one per coordinate joint (`JOINT_NAMES`) and three per spherical joint (`VELOCITY_NAMES`). The length of `qd`, `qdd`, `tau`.",
                    "Configuration entries (Pinocchio's `nq`): one per coordinate joint and four per spherical joint (a unit quaternion, scalar last; `CONFIGURATION`).",
                )
            };
            (
                methods,
                real_methods,
                quote! {
                    #[doc = #dof_doc]
                    pub const DOF: usize = #nv;
                    /// Velocity coordinates (Pinocchio's `nv`), the same as `DOF`.
                    pub const NV: usize = #nv;
                    #[doc = #nq_doc]
                    pub const NQ: usize = #nq;
                    /// Names of the velocity coordinates, in the order of `qd`, `qdd` and `tau`.
                    pub const VELOCITY_NAMES: [&'static str; #nv] = [#(#names),*];
                    /// The quaternions of `q`, in order: each joint's first entry in `q` and in `v`
                    /// (a free-flyer: position then quaternion, 7 in `q` and 6 in `v`; a spherical
                    /// joint: its quaternion, 4 and 3). The other entries are one scalar
                    /// coordinate each, in `q` and `v` alike.
                    pub const CONFIGURATION: [::cogdyn::floating::QuaternionJoint; #nc] = [#(#config),*];
                },
                floating_mechanism_impl(&name, nq, nv),
            )
        }
        None => (
            methods,
            real_methods,
            quote! {
                /// Degrees of freedom (one coordinate per joint that is neither fixed, locked nor a
                /// mimic joint, `JOINT_NAMES` order).
                pub const DOF: usize = #n;
            },
            crate::codegen::tree_mechanism_impl(&name, n, quote!(Self::JOINT_NAMES)),
        ),
        Some(c) => {
            let spec = crate::codegen::ClosedSpec {
                name: &m.name,
                n,
                d: c.dof,
                l: c.labels.len(),
                independent: &c.independent,
                actuated: c.actuated.clone(),
                n_links: nb,
                jac_rows: 6,
                multiplier_doc: vec![
                    "One entry per row of `loop_residual` (`LOOP_ROWS`). Point rows: the force that the".to_string(),
                    "child body exerts on the parent body at the joint point, along the row's direction".to_string(),
                    "in the parent's joint frame (x, y, z, or across a prismatic axis; the child feels".to_string(),
                    "`−λ`). Axis-tilt and twist rows: the moment `λ_k (e_k × u_k)` (world) that the child".to_string(),
                    "exerts on the parent (`e_k` the row's direction on the parent, `u_k` the child's: its".to_string(),
                    "axis for a revolute loop, a child joint-frame axis for a prismatic or fixed one).".to_string(),
                ],
                kinematics: m
                    .frames
                    .iter()
                    .flat_map(|f| {
                        let fname = sanitize(&f.name);
                        [
                            crate::codegen::ClosedKinematics {
                                jacobian: format!("frame_jacobian_{fname}"),
                                bias: Some(format!("frame_acceleration_bias_{fname}")),
                                rows: 6,
                                what: format!("frame `{}` (world-aligned `[ṗ; ω]`)", f.name),
                            },
                            crate::codegen::ClosedKinematics {
                                jacobian: format!("frame_jacobian_local_{fname}"),
                                bias: None,
                                rows: 6,
                                what: format!("frame `{}` in its own axes", f.name),
                            },
                        ]
                    })
                    .collect(),
                flip_rows: c.flip_rows.clone(),
                regressor_params: g.regressor_params,
                derivatives: m.derivatives,
                redundant_rows: c.rank.dropped.len(),
            };
            let api = crate::codegen::closed_api(&spec);
            let imp = crate::codegen::closed_mechanism_impl(&spec);
            let (d, l) = (c.dof, c.labels.len());
            let independent_names = c.independent.iter().map(|&k| m.coordinates[k].as_str());
            let active = m.active.iter();
            let labels = c.labels.iter();
            let redundant: Vec<&String> =
                c.rank.dropped.iter().map(|&r| &c.all_labels[r]).collect();
            let k = redundant.len();
            let redundant = (k > 0).then(|| {
                quote! {
                    /// The loop rows dropped as redundant where the loops close (an
                    /// over-constrained linkage): `loop_redundant_residual`;
                    /// `DynamicsError::RedundantRowNotClosed::row` indexes it.
                    pub const REDUNDANT_LOOP_ROWS: [&'static str; #k] = [#(#redundant),*];
                }
            });
            let [tree, tree_real] = prefix_methods([methods, real_methods.clone()]);
            let kernels = c.kernels;
            (
                quote!(#tree #kernels),
                quote!(#tree_real #api),
                quote! {
                    /// Degrees of freedom of the closed mechanism: the number of independent
                    /// coordinates `θa` (tree coordinates − loop constraint rows).
                    pub const DOF: usize = #d;
                    /// Names of the independent coordinates, in the order of `θa`.
                    pub const COORDINATE_NAMES: [&'static str; #d] = [#(#independent_names),*];
                    /// Number of tree coordinates `θ` of the cut tree.
                    pub const NUM_JOINTS: usize = #n;
                    /// Which tree coordinates are actuated.
                    pub const ACTIVE: [bool; #n] = [#(#active),*];
                    /// What each loop-constraint row (of `loop_residual`, and entry of
                    /// `constraint_forces_at`) is; `DynamicsError::LoopNotClosed::row` indexes it.
                    pub const LOOP_ROWS: [&'static str; #l] = [#(#labels),*];
                    #redundant
                },
                imp,
            )
        }
    };
    quote! {
        #shell

        #include

        #[allow(clippy::too_many_arguments, clippy::neg_multiply, clippy::possible_missing_comma, clippy::approx_constant, clippy::excessive_precision, clippy::unnecessary_cast)]
        impl<T: ::cogdyn::SimdReal> #name<T> {
            #dof_items
            /// Number of moving bodies (`G` stacks `6 × NUM_LINKS` rows).
            pub const NUM_LINKS: usize = #nb;
            /// Coordinate names: the joints they are the angle or displacement of.
            pub const JOINT_NAMES: [&'static str; #n] = [#(#joint_names),*];
            /// Body names (the link each joint moves, with its fixed links merged in).
            pub const LINK_NAMES: [&'static str; #nb] = [#(#link_names),*];
            /// Named frames, the order of `inverse_dynamics_with_wrenches`' wrenches.
            pub const FRAME_NAMES: [&'static str; #nf] = [#(#frame_names),*];
            /// The joint that moves each body (`JOINT_NAMES` for coordinate joints; mimic joints
            /// follow a coordinate).
            pub const BODY_JOINTS: [&'static str; #nb] = [#(#body_joints),*];
            /// Parent body of each body (`None`: the ground).
            pub const PARENTS: [::core::option::Option<usize>; #nb] = [#(#parents),*];
            /// Which bodies' joints are prismatic (the others are revolute, spherical or a floating
            /// base's free-flyer).
            pub const PRISMATIC: [bool; #nb] = [#(#prismatic),*];
            /// `COG_JACOBIAN_STRUCTURE[i][k]`: whether column `k` of `G_i` can be nonzero
            /// (coordinate `k` is on body `i`'s path from the ground; a floating base's six move
            /// every body). Independent branches give zero blocks.
            pub const COG_JACOBIAN_STRUCTURE: [[bool; #nv]; #nb] = [#(#structure),*];
            #costs

            #methods
            #(#helpers)*
        }

        // Solves, forward dynamics and loop closure compare and branch: real scalars only.
        #[allow(clippy::too_many_arguments)]
        impl<T: ::cogdyn::Real> #name<T> {
            #real_methods
            #unprefixed
        }

        #mechanism_impl
    }
}
