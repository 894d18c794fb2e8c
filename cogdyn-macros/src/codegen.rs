//! Emission of the generated struct, its methods and its `Mechanism` impl.
//!
//! Every method is one straight-line kernel: inputs bound to named locals (`th1`, `dth1`, …),
//! CSE'd temporaries (`s1`, `c12`, `t3`, …) from [`crate::sym::emit`], and the result built in
//! place. No loops over links, no heap; kernels longer than `max_statements` (default 800) are
//! split into helper functions by the emitter.

use proc_macro2::{Ident, Span, TokenStream};
use quote::quote;

use crate::dynamics::Symbolic;
use crate::emit::{self, Args, Shape, cost_line, doc_lines, matrix, vector};
use crate::model::{Closure, JointKind, Mechanism};
use crate::sym::{self, EmitOptions, NodeId, OpCount};

/// Longest formula shown in a doc comment; longer ones are summarised.
const MAX_DOC_FORMULA: usize = 240;

/// Rust identifiers of the kernel inputs, chosen once so user names never collide with the
/// emitter's temporaries (`t<n>`, `s<label>`, `c<label>`).
pub struct Names {
    pub q: Vec<String>,
    pub qd: Vec<String>,
    pub qdd: Vec<String>,
    pub params: Vec<String>,
}

impl Names {
    fn new(m: &Mechanism) -> Self {
        let mut taken: Vec<String> = Vec::new();
        let mut pick = |base: String| {
            let mut name = base.clone();
            if looks_like_temporary(&name) || is_reserved(&name) {
                name = format!("q_{base}");
            }
            while taken.contains(&name) {
                name.push('_');
            }
            taken.push(name.clone());
            name
        };
        let q: Vec<String> = m.joints.iter().map(|j| pick(j.name.clone())).collect();
        let qd = m
            .joints
            .iter()
            .map(|j| pick(format!("d{}", j.name)))
            .collect();
        let qdd = m
            .joints
            .iter()
            .map(|j| pick(format!("dd{}", j.name)))
            .collect();
        let params = m.params.iter().map(|p| pick(p.name.clone())).collect();
        Names { q, qd, qdd, params }
    }
}

/// `t12`, `s1`, `c1_10`, … are the emitter's.
fn looks_like_temporary(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some('t' | 's' | 'c' | 'h'))
        && !chars.as_str().is_empty()
        && chars
            .as_str()
            .chars()
            .all(|c| c.is_ascii_digit() || c == '_')
}

/// Names the kernels use for their own arguments and locals.
fn is_reserved(name: &str) -> bool {
    matches!(name, "q" | "qd" | "qdd" | "tau" | "h" | "b" | "T")
        || crate::frontend::naming::is_keyword(name)
}

fn ident(name: &str) -> Ident {
    Ident::new(name, Span::call_site())
}

/// One emitted kernel.
struct Kernel {
    body: TokenStream,
    outputs: Vec<TokenStream>,
    helpers: Vec<TokenStream>,
    ops: OpCount,
}

struct Gen<'a> {
    m: &'a Mechanism,
    sym: Symbolic,
    names: Names,
    helpers: Vec<TokenStream>,
    /// (function name, op count) in emission order, for the cost table.
    costs: Vec<(String, OpCount)>,
    /// Prefix of every kernel's name: empty, or `tree_` when the kernels are the cut tree's
    /// and the public API is the closed mechanism's.
    prefix: &'static str,
    /// Methods that compare or branch (solves, forward dynamics): `impl<T: Real>` only; the
    /// straight-line kernels are `impl<T: SimdReal>`.
    real_methods: TokenStream,
    /// The number of inertial parameters, once the regressor kernels are emitted.
    regressor_params: Option<usize>,
}

impl Gen<'_> {
    /// Emits `outputs` as one straight-line kernel; binds only the inputs it reads.
    /// The generated name of kernel `name`.
    fn fident(&self, name: &str) -> Ident {
        ident(&format!("{}{name}", self.prefix))
    }

    fn kernel(&mut self, fn_name: &str, outputs: &[NodeId]) -> Kernel {
        let full = format!("{}{fn_name}", self.prefix);
        self.kernel_raw(&full, outputs)
    }

    /// [`Gen::kernel`] for a name that already carries the prefix.
    fn kernel_raw(&mut self, fn_name: &str, outputs: &[NodeId]) -> Kernel {
        let opts = EmitOptions {
            scalar: quote!(T),
            max_stmts: self.m.max_statements,
            helper_prefix: format!("__{fn_name}"),
            call_prefix: quote!(Self::),
        };
        let emitted = sym::emit(&self.sym.g, outputs, &opts);
        let mut used: Vec<NodeId> = Vec::new();
        for &o in outputs {
            for v in self.sym.g.free_vars(o) {
                if !used.contains(&v) {
                    used.push(v);
                }
            }
        }
        let mut prologue = Vec::new();
        for (k, c) in self.sym.coords.iter().enumerate() {
            for (node, arg, name) in [
                (c.q, "q", &self.names.q[c.joint]),
                (c.qd, "qd", &self.names.qd[c.joint]),
                (c.qdd, "qdd", &self.names.qdd[c.joint]),
            ] {
                if used.contains(&node) {
                    let (local, arg) = (ident(name), ident(arg));
                    prologue.push(quote!(let #local = #arg[#k];));
                }
            }
        }
        for ((p, name), param) in self
            .sym
            .params
            .iter()
            .zip(&self.names.params)
            .zip(&self.m.params)
        {
            if used.contains(p) {
                // The field keeps the declared name; the local may be renamed away from the
                // emitter's temporaries.
                let (local, field) = (
                    ident(name),
                    crate::frontend::naming::field_ident(&param.name),
                );
                prologue.push(quote!(let #local = self.#field;));
            }
        }
        let stmts = emitted.stmts;
        self.costs.push((fn_name.to_string(), emitted.ops));
        Kernel {
            body: quote!(#(#prologue)* #(#stmts)*),
            outputs: emitted.outputs,
            helpers: emitted.helpers,
            ops: emitted.ops,
        }
    }

    fn take_helpers(&mut self, k: &mut Kernel) {
        self.helpers.append(&mut k.helpers);
    }

    fn formula(&self, e: NodeId) -> String {
        let s = self.sym.g.display(e);
        if s.chars().count() > MAX_DOC_FORMULA {
            format!("(long expression, {} characters)", s.len())
        } else {
            s
        }
    }

    fn coord_headers(&self) -> String {
        self.sym
            .coords
            .iter()
            .map(|c| format!("∂/∂{}", self.sym.g.display(c.q)))
            .collect::<Vec<_>>()
            .join(" | ")
    }

    /// A markdown table of a matrix of expressions, rows labelled.
    fn table(&self, labels: &[&str], rows: &[Vec<NodeId>]) -> Vec<String> {
        let mut out = vec![
            format!("| | {} |", self.coord_headers()),
            format!("|---|{}", "---|".repeat(self.m.joints.len())),
        ];
        for (label, row) in labels.iter().zip(rows) {
            let cells: Vec<String> = row
                .iter()
                .map(|&e| format!("`{}`", self.formula(e)))
                .collect();
            out.push(format!("| {label} | {} |", cells.join(" | ")));
        }
        out
    }
}

impl emit::Backend for Gen<'_> {
    fn body(
        &mut self,
        fn_name: &str,
        outputs: &[NodeId],
    ) -> (TokenStream, Vec<TokenStream>, OpCount) {
        let mut k = self.kernel_raw(fn_name, outputs);
        self.take_helpers(&mut k);
        (k.body, k.outputs, k.ops)
    }

    fn fn_ident(&self, name: &str) -> Ident {
        self.fident(name)
    }

    fn coordinates_type(&self) -> TokenStream {
        let n = self.sym.coords.len();
        quote!(::cogdyn::nalgebra::SVector<T, #n>)
    }

    fn record_cost(&mut self, function: String, ops: OpCount) {
        self.costs.push((function, ops));
    }
}

pub fn generate(m: &Mechanism) -> Result<TokenStream, syn::Error> {
    let names = Names::new(m);
    let sym = Symbolic::build(m, &names);
    let implicit = m.closure == Closure::Implicit;
    let mut gen_ = Gen {
        m,
        sym,
        names,
        helpers: Vec::new(),
        costs: Vec::new(),
        prefix: if implicit { "tree_" } else { "" },
        real_methods: TokenStream::new(),
        regressor_params: None,
    };
    let mut methods = methods(&mut gen_);
    methods.extend(loop_kernels(&mut gen_));
    let name = crate::frontend::naming::user_ident(&m.name);
    let vis = &m.vis;
    let attrs = &m.attrs;
    let n_tree = m.joints.len();
    let dof = m.dof;
    let n_links = m.links.len();

    let n_act = m.joints.iter().filter(|j| j.active).count();
    let shell = emit::shell(emit::Shell {
        attrs,
        doc: doc_lines(&struct_docs(&gen_)),
        vis,
        name: &name,
        params: &m.params,
        extra: implicit
            .then(|| closed_fields(n_tree, n_act))
            .into_iter()
            .collect(),
        closed: implicit,
    });
    let joint_names = m.joints.iter().map(|j| j.name.as_str());
    let link_names = m.links.iter().map(|l| l.name.as_str());
    let active = m.joints.iter().map(|j| j.active);
    let closed = if implicit {
        closed_api(&planar_spec(&gen_))
    } else {
        TokenStream::new()
    };
    let mechanism_impl = if implicit {
        closed_mechanism_impl(&planar_spec(&gen_))
    } else {
        tree_mechanism_impl(
            &crate::frontend::naming::user_ident(&m.name),
            m.dof,
            quote!(Self::COORDINATE_NAMES),
        )
    };
    if let Some(fault) = gen_.sym.g.fault() {
        return Err(fold_error(fault, m.name_span));
    }
    let helpers = &gen_.helpers;
    let real_methods = &gen_.real_methods;
    let costs = emit::cost_table(&gen_.costs);
    let independent_names = m.independent.iter().map(|&j| m.joints[j].name.as_str());
    // What each row of `loop_residual` (and entry of `constraint_forces_at`) is.
    let loop_rows = (!m.loops.is_empty()).then(|| {
        let labels: Vec<String> = loop_labels(m)
            .into_iter()
            .enumerate()
            .filter(|(r, _)| !m.redundant_rows.contains(r))
            .map(|(_, l)| l)
            .collect();
        let l = labels.len();
        let redundant: Vec<String> = (m.redundant_rows.iter())
            .map(|&r| loop_labels(m)[r].clone())
            .collect();
        let k = redundant.len();
        let redundant = (k > 0).then(|| {
            quote! {
                /// The loop rows dropped as redundant where the loops close (an over-constrained
                /// linkage): `loop_redundant_residual`; `DynamicsError::RedundantRowNotClosed::row`
                /// indexes it.
                pub const REDUNDANT_LOOP_ROWS: [&'static str; #k] = [#(#redundant),*];
            }
        });
        quote! {
            /// What each loop-constraint row (of `loop_residual`, and entry of
            /// `constraint_forces_at`) is; `DynamicsError::LoopNotClosed::row` indexes it.
            pub const LOOP_ROWS: [&'static str; #l] = [#(#labels),*];
            #redundant
        }
    });

    Ok(quote! {
        #shell

        // Folded constants such as `0.7853981633974483` (π/4) are exact, not approximations.
        #[allow(clippy::too_many_arguments, clippy::neg_multiply, clippy::possible_missing_comma, clippy::approx_constant)]
        impl<T: ::cogdyn::SimdReal> #name<T> {
            /// Degrees of freedom: the number of independent coordinates `θa`.
            pub const DOF: usize = #dof;
            /// Names of the independent coordinates, in the order of `θa`.
            pub const COORDINATE_NAMES: [&'static str; #dof] = [#(#independent_names),*];
            /// Number of tree joints (coordinates of the cut tree `θ`).
            pub const NUM_JOINTS: usize = #n_tree;
            /// Number of moving links (rows of `G` are `3 × NUM_LINKS`).
            pub const NUM_LINKS: usize = #n_links;
            /// Tree joint names, declaration order.
            pub const JOINT_NAMES: [&'static str; #n_tree] = [#(#joint_names),*];
            /// Link names, in the order of the stacked `G`.
            pub const LINK_NAMES: [&'static str; #n_links] = [#(#link_names),*];
            /// Which tree joints are actuated.
            pub const ACTIVE: [bool; #n_tree] = [#(#active),*];
            #loop_rows
            #costs

            #methods
            #(#helpers)*
        }

        // Solves, forward dynamics and loop closure compare and branch: real scalars only.
        #[allow(clippy::too_many_arguments)]
        impl<T: ::cogdyn::Real> #name<T> {
            #real_methods
            #closed
        }

        #mechanism_impl
    }
    .into_iter()
    .map(unsuffix)
    .collect())
}

/// The error for a fault of the symbolic engine that no value check caught: every value is
/// checked at its token first, so this is a combination of finite values that is not (a mass of
/// 1e308 times a COG of 1e308), reported at the struct's name.
pub fn fold_error(fault: &sym::Fault, span: Span) -> syn::Error {
    syn::Error::new(
        span,
        format!(
            "the mechanism's numbers cannot be combined: {fault} (values of physical size \
             avoid this; check masses, inertias, lengths and gravity for extreme magnitudes)"
        ),
    )
}

/// `2usize` → `2`, `0f64` → `0.0`: `quote!` suffixes interpolated numbers; the generated code
/// reads better without (the types are fixed by the surrounding code).
fn unsuffix(tt: proc_macro2::TokenTree) -> proc_macro2::TokenTree {
    use proc_macro2::{Group, Literal, TokenTree};
    match tt {
        TokenTree::Group(g) => {
            let inner: TokenStream = g.stream().into_iter().map(unsuffix).collect();
            let mut out = Group::new(g.delimiter(), inner);
            out.set_span(g.span());
            TokenTree::Group(out)
        }
        TokenTree::Literal(l) => {
            let text = l.to_string();
            if let Some(n) = text
                .strip_suffix("usize")
                .and_then(|d| d.parse::<usize>().ok())
            {
                TokenTree::Literal(Literal::usize_unsuffixed(n))
            } else if let Some(x) = text.strip_suffix("f64").and_then(|d| d.parse::<f64>().ok()) {
                TokenTree::Literal(Literal::f64_unsuffixed(x))
            } else {
                TokenTree::Literal(l)
            }
        }
        other => other,
    }
}

/// `impl Mechanism` of a tree or explicitly closed mechanism (planar or spatial): the kernels
/// themselves. `names` is the path of the coordinate-name constant.
pub(crate) fn tree_mechanism_impl(name: &Ident, n: usize, names: TokenStream) -> TokenStream {
    let v = quote!(::cogdyn::nalgebra::SVector<T, #n>);
    quote! {
        impl<T: ::cogdyn::Real> ::cogdyn::Mechanism<T, #n> for #name<T> {
            const JOINT_NAMES: [&'static str; #n] = #names;
            #[inline]
            fn mass_matrix(&self, q: &#v) -> ::cogdyn::nalgebra::SMatrix<T, #n, #n> {
                #name::mass_matrix(self, q)
            }
            #[inline]
            fn bias(&self, q: &#v, qd: &#v) -> #v {
                #name::bias(self, q, qd)
            }
            #[inline]
            fn gravity_torques(&self, q: &#v) -> #v {
                #name::gravity_torques(self, q)
            }
            #[inline]
            fn inverse_dynamics(&self, q: &#v, qd: &#v, qdd: &#v) -> #v {
                #name::inverse_dynamics(self, q, qd, qdd)
            }
            #[inline]
            fn forward_dynamics(&self, q: &#v, qd: &#v, tau: &#v) -> ::core::result::Result<#v, ::cogdyn::DynamicsError> {
                #name::forward_dynamics(self, q, qd, tau)
            }
            #[inline]
            fn kinetic_energy(&self, q: &#v, qd: &#v) -> T {
                #name::kinetic_energy(self, q, qd)
            }
            #[inline]
            fn potential_energy(&self, q: &#v) -> T {
                #name::potential_energy(self, q)
            }
        }
    }
}

/// What the closed-loop emission needs to know of an implicitly closed mechanism, planar or
/// spatial: its name, dimensions and coordinate split. The generated API is written in terms of
/// the cut tree's kernels (`tree_mass_matrix`, `tree_inverse_dynamics`, `tree_cog_jacobians`,
/// `tree_kinetic_energy`, `tree_potential_energy`), the loop kernels (`loop_residual`,
/// `loop_jacobian`, `loop_bias`), the fields of [`closed_fields`] and `cogdyn::closed`.
pub struct ClosedSpec<'a> {
    pub name: &'a str,
    /// Tree coordinates `N`.
    pub n: usize,
    /// Degrees of freedom `D`.
    pub d: usize,
    /// Loop-constraint rows `L = N − D`.
    pub l: usize,
    /// Indices of `θa` in `θ`, ascending.
    pub independent: &'a [usize],
    /// Indices of the actuated coordinates in `θ`, ascending.
    pub actuated: Vec<usize>,
    pub n_links: usize,
    /// Rows of one link's COG Jacobian (3 planar, 6 spatial).
    pub jac_rows: usize,
    /// Doc lines of `constraint_forces_at` saying what each entry of `λ` is.
    pub multiplier_doc: Vec<String>,
    /// Named points and frames: their tree kernels, to be offered in `θa` as `<jacobian>_at`
    /// and `<bias>_at`.
    pub kinematics: Vec<ClosedKinematics>,
    /// Per entry of the generated `loop_alignment` kernel (none: no such kernel), the
    /// `LOOP_ROWS` row reported when that entry is not positive (`LoopKernels::loop_flipped`).
    pub flip_rows: Vec<usize>,
    /// Rows of the generated `loop_redundant_residual` (none: no such kernel;
    /// `LoopKernels::loop_redundant`).
    pub redundant_rows: usize,
    /// Inertial parameters `P` of the cut tree's `tree_inertial_parameters`, when it is
    /// generated (`derivatives`, the default, or runtime inertial parameters); `tree_regressor`
    /// comes with `derivatives`.
    pub regressor_params: Option<usize>,
    /// Whether the cut tree's `tree_inverse_dynamics_derivatives`, `loop_bias_derivative` and
    /// `tree_regressor` are generated (`cogdyn::closed::DerivativeKernels`, and so
    /// `ClosedDerivatives`, and `regressor_at`).
    pub derivatives: bool,
}

/// A point's or frame's tree kernels (names without the `tree_` prefix).
pub struct ClosedKinematics {
    /// `*_jacobian_*` kernel (`R × N`).
    pub jacobian: String,
    /// Its `J̇θ̇` kernel, if the quantity has one.
    pub bias: Option<String>,
    /// Rows `R`.
    pub rows: usize,
    /// What it is, for the docs (``point `tip` ``).
    pub what: String,
}

impl ClosedSpec<'_> {
    /// Actuators `A`.
    fn a(&self) -> usize {
        self.actuated.len()
    }
}

/// The fields (and their defaults) an implicitly closed mechanism adds to its struct. None of
/// them is hidden state: the struct stays `Copy + Send + Sync`.
pub fn closed_fields(n: usize, n_act: usize) -> (TokenStream, TokenStream) {
    (
        quote! {
            /// Weights `w` of the minimum-norm actuator torques, `min τᵀ diag(w) τ`, one per
            /// actuated joint (`ACTUATED` order). Default: all one.
            pub actuator_weights: ::cogdyn::nalgebra::SVector<T, #n_act>,
            /// Tolerance, iteration budget and continuation step of the loop-closure solves.
            /// Default: `64 ε`, 50 iterations, steps of 0.1.
            pub loop_options: ::cogdyn::closed::LoopOptions<T>,
            /// Tree coordinates `θ` in the assembly mode to close the loops in: `solve` (and
            /// so the `Mechanism` methods) closes the loops at this configuration's own
            /// independent coordinates, then walks to the requested `θa` by continuation.
            /// Default: all zero, which is a dead centre of many linkages (a parallelogram laid
            /// flat): set it. To follow a motion, keep the last closed configuration yourself
            /// (`solve_from`, `tracking`).
            pub assembly_mode: ::cogdyn::nalgebra::SVector<T, #n>,
        },
        quote! {
            actuator_weights: ::cogdyn::nalgebra::SVector::<T, #n_act>::repeat(T::one()),
            loop_options: ::core::default::Default::default(),
            assembly_mode: ::cogdyn::nalgebra::SVector::<T, #n>::zeros(),
        },
    )
}

/// Every loop row's label (2 per loop joint, in order), redundant ones included.
fn loop_labels(m: &Mechanism) -> Vec<String> {
    m.loops
        .iter()
        .flat_map(|lj| {
            let rows = match lj.kind {
                JointKind::Revolute => ["x gap", "y gap"],
                JointKind::Prismatic { .. } => ["offset across the axis", "relative angle"],
            };
            rows.map(|r| format!("{}: {r}", lj.name))
        })
        .collect()
}

/// The rank of a run-time closure's loop rows where the loops close ([`crate::rank`]), on the
/// cut tree's symbolic rows (2 per loop joint, in order); `m.closure` must be implicit.
pub fn loop_rank(m: &Mechanism) -> crate::rank::Rank {
    let names = Names::new(m);
    let sym = Symbolic::build(m, &names);
    let coords: Vec<NodeId> = sym.coords.iter().map(|c| c.q).collect();
    let fixed: Vec<(NodeId, f64)> = (sym.params.iter().copied())
        .zip(m.params.iter().map(|p| p.default))
        .collect();
    crate::rank::assembled_rank(&sym.g, &sym.loop_rows, &sym.loop_jac, &[], &coords, &fixed)
}

/// The planar mechanism's [`ClosedSpec`].
fn planar_spec<'a>(g: &Gen<'a>) -> ClosedSpec<'a> {
    let m = g.m;
    let n = m.joints.len();
    ClosedSpec {
        name: &m.name,
        n,
        d: m.dof,
        l: 2 * m.loops.len() - m.redundant_rows.len(),
        independent: &m.independent,
        actuated: (0..n).filter(|&j| m.joints[j].active).collect(),
        n_links: m.links.len(),
        jac_rows: 3,
        multiplier_doc: [
            "Two entries per loop joint, in declaration order. Revolute: the force (ground-frame",
            "x, y) that the child link exerts on the parent link at the joint (the child feels",
            "`−λ`). Prismatic: the force perpendicular to the axis on the parent, then the moment",
            "on the parent.",
        ]
        .map(String::from)
        .to_vec(),
        kinematics: m
            .links
            .iter()
            .flat_map(|l| &l.points)
            .map(|p| ClosedKinematics {
                jacobian: format!("point_jacobian_{}", p.name),
                bias: Some(format!("point_acceleration_bias_{}", p.name)),
                rows: 2,
                what: format!("point `{}`", p.name),
            })
            .collect(),
        // Planar loop joints turn about parallel axes: they cannot close turned over.
        flip_rows: Vec::new(),
        redundant_rows: m.redundant_rows.len(),
        regressor_params: g.regressor_params,
        derivatives: m.derivatives,
    }
}

/// The inherent items of an implicitly closed mechanism: its index constants and the COG
/// Jacobians (whose link count a trait cannot carry). Everything else is
/// `cogdyn::closed::ClosedMechanism`'s, from [`closed_mechanism_impl`].
pub fn closed_api(spec: &ClosedSpec) -> TokenStream {
    let (n, d, l, a) = (spec.n, spec.d, spec.l, spec.a());
    let independent = spec.independent;
    let dependent: Vec<usize> = (0..n).filter(|j| !independent.contains(j)).collect();
    let actuated = &spec.actuated;
    let n_links = spec.n_links;
    let jr = spec.jac_rows;
    let jac_doc = format!(
        " COG Jacobians of the closed mechanism `G_i = G_i,tree E` ({jr} × DOF) at a closed `q`."
    );
    let vn = quote!(::cogdyn::nalgebra::SVector<T, #n>);
    let vd = quote!(::cogdyn::nalgebra::SVector<T, #d>);
    let res = quote!(::core::result::Result);
    let err = quote!(::cogdyn::DynamicsError);
    let mut kinematics = TokenStream::new();
    if let Some(p) = spec.regressor_params {
        kinematics.extend(quote! {
            /// The inertial parameters `π` (the cut tree's: every link's, in `LINK_NAMES` order,
            /// laid out as in `tree_inertial_parameters`).
            #[inline]
            pub fn inertial_parameters(&self) -> ::cogdyn::nalgebra::SVector<T, #p> {
                self.tree_inertial_parameters()
            }
        });
    }
    if let (Some(p), true) = (spec.regressor_params, spec.derivatives) {
        let mat = quote!(::cogdyn::nalgebra::SMatrix<T, #d, #p>);
        kinematics.extend(quote! {
            /// The regressor in the independent coordinates at a closed `q`:
            /// `Y_a = Eᵀ Y_tree(θ, E θ̇a, E θ̈a + γ)`, so that
            /// `regressor_at(q, qda, qdda) · inertial_parameters()` is
            /// `generalized_forces_at(q, qda, qdda)` (the generalized forces on `θa`; the
            /// actuator torques are `inverse_dynamics_at`'s distribution of them).
            ///
            /// # Errors
            /// `SingularConstraint` when `Φp` is singular at `q`; `NonFinite` for a NaN/∞ rate.
            pub fn regressor_at(&self, q: &#vn, qda: &#vd, qdda: &#vd) -> #res<#mat, #err> {
                let (e, qd, qdd) =
                    ::cogdyn::closed::ClosedMechanism::joint_motion_and_map(self, q, qda, qdda)?;
                ::core::result::Result::Ok(e.transpose() * self.tree_regressor(q, &qd, &qdd))
            }
        });
    }
    for k in &spec.kinematics {
        let r = k.rows;
        let tree_jac = ident(&format!("tree_{}", k.jacobian));
        let jac_at = ident(&format!("{}_at", k.jacobian));
        let doc = format!(
            " Jacobian of {} in the independent coordinates, `J E` ({r} × DOF), at a closed `q` (its position is the tree kernel's at `q`).",
            k.what
        );
        kinematics.extend(quote! {
            #[doc = #doc]
            ///
            /// # Errors
            /// `SingularConstraint` when `Φp` is singular at `q`.
            pub fn #jac_at(&self, q: &#vn) -> #res<::cogdyn::nalgebra::SMatrix<T, #r, #d>, #err> {
                ::cogdyn::closed::ClosedMechanism::jacobian_at(self, q, &self.#tree_jac(q))
            }
        });
        if let Some(bias) = &k.bias {
            let tree_bias = ident(&format!("tree_{bias}"));
            let bias_at = ident(&format!("{bias}_at"));
            let doc = format!(
                " `J̇ θ̇` of {} in the independent coordinates, with the loops' acceleration term: its acceleration is `J E θ̈a + J γ + J̇ θ̇` (`θ̇ = E θ̇a`), this is `J γ + J̇ θ̇`.",
                k.what
            );
            kinematics.extend(quote! {
                #[doc = #doc]
                ///
                /// # Errors
                /// `SingularConstraint` when `Φp` is singular at `q`.
                pub fn #bias_at(&self, q: &#vn, qda: &#vd) -> #res<::cogdyn::nalgebra::SVector<T, #r>, #err> {
                    let j = self.#tree_jac(q);
                    ::cogdyn::closed::ClosedMechanism::acceleration_bias_at(self, q, qda, &j, |qd| self.#tree_bias(q, qd))
                }
            });
        }
    }
    quote! {
        #kinematics

        /// Indices of the independent coordinates `θa` in the tree coordinates `θ`.
        pub const INDEPENDENT: [usize; #d] = [#(#independent),*];
        /// Indices of the dependent coordinates `θp` (solved from the loops) in `θ`.
        pub const DEPENDENT: [usize; #l] = [#(#dependent),*];
        /// Indices of the actuated joints in `θ` (the order of actuator torques).
        pub const ACTUATED: [usize; #a] = [#(#actuated),*];

        #[doc = #jac_doc]
        ///
        /// # Errors
        /// `SingularConstraint` when `Φp` is singular at `q`.
        pub fn cog_jacobians_at(&self, q: &#vn)
            -> ::core::result::Result<[::cogdyn::nalgebra::SMatrix<T, #jr, #d>; #n_links], ::cogdyn::DynamicsError>
        {
            let e = ::cogdyn::closed::ClosedMechanism::velocity_map(self, q)?;
            Ok(self.tree_cog_jacobians(q).map(|g| g * e))
        }
    }
}

/// The trait impls of an implicitly closed mechanism: `LoopKernels` and `TreeKernels` (its
/// kernels), `ClosedMechanism` (its constants and fields; the closed-loop numerics are the
/// trait's provided methods) and `Mechanism` in the independent coordinates, whose loop solves
/// start from `assembly_mode` (stateless: equal inputs, equal outputs).
pub fn closed_mechanism_impl(spec: &ClosedSpec) -> TokenStream {
    let name = ident(spec.name);
    let (n, d, l, a) = (spec.n, spec.d, spec.l, spec.a());
    let independent = spec.independent;
    let dependent: Vec<usize> = (0..n).filter(|j| !independent.contains(j)).collect();
    let actuated = &spec.actuated;
    let multiplier_doc = doc_lines(&spec.multiplier_doc);
    let vn = quote!(::cogdyn::nalgebra::SVector<T, #n>);
    let vl = quote!(::cogdyn::nalgebra::SVector<T, #l>);
    let v = quote!(::cogdyn::nalgebra::SVector<T, #d>);
    let mat = quote!(::cogdyn::nalgebra::SMatrix<T, #d, #d>);
    let res = quote!(::core::result::Result);
    let err = quote!(::cogdyn::DynamicsError);
    let closed = quote!(::cogdyn::closed);
    let solve = quote!(#closed::ClosedMechanism::solve(self, q));
    let flipped = if spec.flip_rows.is_empty() {
        TokenStream::new()
    } else {
        let (k, rows): (Vec<usize>, Vec<usize>) =
            spec.flip_rows.iter().copied().enumerate().unzip();
        quote! {
            #[inline]
            fn loop_flipped(&self, q: &#vn) -> ::core::option::Option<usize> {
                let a = #name::loop_alignment(self, q);
                // `!(a > 0)`: a NaN is not an assembly either.
                #( if !(a[#k] > T::zero()) { return ::core::option::Option::Some(#rows); } )*
                ::core::option::Option::None
            }
        }
    };
    let redundant = if spec.redundant_rows == 0 {
        TokenStream::new()
    } else {
        let k = 0..spec.redundant_rows;
        quote! {
            #[inline]
            fn loop_redundant(&self, q: &#vn, bound: T) -> ::core::option::Option<(usize, T)> {
                let r = #name::loop_redundant_residual(self, q);
                // `!(|r| <= bound)`: a NaN is not closed either.
                #( if !(r[#k].abs() <= bound) { return ::core::option::Option::Some((#k, r[#k].abs())); } )*
                ::core::option::Option::None
            }
        }
    };
    let derivative_kernels = if spec.derivatives {
        let mn = quote!(::cogdyn::nalgebra::SMatrix<T, #n, #n>);
        quote! {
            impl<T: ::cogdyn::Real> #closed::DerivativeKernels<T, #n, #l> for #name<T> {
                #[inline]
                fn tree_inverse_dynamics_derivatives(&self, q: &#vn, qd: &#vn, qdd: &#vn) -> (#mn, #mn) {
                    #name::tree_inverse_dynamics_derivatives(self, q, qd, qdd)
                }
                #[inline]
                fn loop_bias_derivative(&self, q: &#vn, qd: &#vn) -> ::cogdyn::nalgebra::SMatrix<T, #l, #n> {
                    #name::loop_bias_derivative(self, q, qd)
                }
            }
        }
    } else {
        TokenStream::new()
    };
    quote! {
        impl<T: ::cogdyn::Real> #closed::LoopKernels<T, #n, #l> for #name<T> {
            #[inline]
            fn loop_residual(&self, q: &#vn) -> #vl {
                #name::loop_residual(self, q)
            }
            #[inline]
            fn loop_jacobian(&self, q: &#vn) -> ::cogdyn::nalgebra::SMatrix<T, #l, #n> {
                #name::loop_jacobian(self, q)
            }
            #[inline]
            fn loop_bias(&self, q: &#vn, qd: &#vn) -> #vl {
                #name::loop_bias(self, q, qd)
            }
            #flipped
            #redundant
        }

        #derivative_kernels

        impl<T: ::cogdyn::Real> #closed::TreeKernels<T, #n> for #name<T> {
            #[inline]
            fn tree_mass_matrix(&self, q: &#vn) -> ::cogdyn::nalgebra::SMatrix<T, #n, #n> {
                #name::tree_mass_matrix(self, q)
            }
            #[inline]
            fn tree_inverse_dynamics(&self, q: &#vn, qd: &#vn, qdd: &#vn) -> #vn {
                #name::tree_inverse_dynamics(self, q, qd, qdd)
            }
            #[inline]
            fn tree_kinetic_energy(&self, q: &#vn, qd: &#vn) -> T {
                #name::tree_kinetic_energy(self, q, qd)
            }
            #[inline]
            fn tree_potential_energy(&self, q: &#vn) -> T {
                #name::tree_potential_energy(self, q)
            }
        }

        /// The closed-loop API (`solve`, `solve_from`, `tracking`, `mass_matrix_at`,
        /// `inverse_dynamics_at`, `forward_dynamics_at`, …) is this trait's; bring it into scope
        /// with `use cogdyn::prelude::*;`.
        ///
        /// `constraint_forces_at` returns:
        #multiplier_doc
        impl<T: ::cogdyn::Real> #closed::ClosedMechanism<T, #n, #d, #l, #a> for #name<T> {
            const PARTITION: #closed::Partition<#d, #l> = #closed::Partition {
                independent: [#(#independent),*],
                dependent: [#(#dependent),*],
            };
            const ACTUATED: [usize; #a] = [#(#actuated),*];
            const COORDINATE_NAMES: [&'static str; #d] = #name::<T>::COORDINATE_NAMES;
            #[inline]
            fn actuator_weights(&self) -> ::cogdyn::nalgebra::SVector<T, #a> {
                self.actuator_weights
            }
            #[inline]
            fn loop_options(&self) -> #closed::LoopOptions<T> {
                self.loop_options
            }
            #[inline]
            fn assembly_mode(&self) -> #vn {
                self.assembly_mode
            }
        }

        /// In the independent coordinates `θa`; `τ` here is the generalized force on `θa`
        /// (`Sᵀ τ_act`). Every call closes the loops from `assembly_mode` (use
        /// `ClosedMechanism::tracking` to warm-start a simulation instead). If they cannot be
        /// closed, the infallible methods return NaN entries; `forward_dynamics`,
        /// `inverse_dynamics_checked` and `forward_dynamics_checked` return the typed error.
        impl<T: ::cogdyn::Real> ::cogdyn::Mechanism<T, #d> for #name<T> {
            const JOINT_NAMES: [&'static str; #d] = Self::COORDINATE_NAMES;
            fn mass_matrix(&self, q: &#v) -> #mat {
                #closed::Via::via_mass_matrix(self, #solve)
            }
            fn bias(&self, q: &#v, qd: &#v) -> #v {
                #closed::Via::via_bias(self, #solve, qd)
            }
            fn gravity_torques(&self, q: &#v) -> #v {
                #closed::Via::via_gravity_torques(self, #solve)
            }
            fn inverse_dynamics(&self, q: &#v, qd: &#v, qdd: &#v) -> #v {
                #closed::Via::via_inverse_dynamics_or_nan(self, #solve, qd, qdd)
            }
            fn forward_dynamics(&self, q: &#v, qd: &#v, tau: &#v) -> #res<#v, #err> {
                #closed::Via::via_forward_dynamics(self, #solve, qd, tau)
            }
            fn kinetic_energy(&self, q: &#v, qd: &#v) -> T {
                #closed::Via::via_kinetic_energy(self, #solve, qd)
            }
            fn potential_energy(&self, q: &#v) -> T {
                #closed::Via::via_potential_energy(self, #solve)
            }
            fn inverse_dynamics_checked(&self, q: &#v, qd: &#v, qdd: &#v) -> #res<#v, #err> {
                #closed::Via::via_inverse_dynamics(self, #solve, qd, qdd)
            }
            fn forward_dynamics_checked(&self, q: &#v, qd: &#v, tau: &#v) -> #res<#v, #err> {
                #closed::Via::via_forward_dynamics(self, #solve, qd, tau)
            }
        }
    }
}

/// Loop kernels: `Φ`, `Φ_θ`, `(d/dt Φ_θ) θ̇` (implicit closure, with the `LoopKernels` impl),
/// or the residual and joint positions of an explicit closure (to check the formulas).
fn loop_kernels(g: &mut Gen) -> TokenStream {
    let m = g.m;
    let mut out = TokenStream::new();
    let n = g.sym.coords.len();
    let vec_n = quote!(::cogdyn::nalgebra::SVector<T, #n>);
    let l = g.sym.loop_rows.len();
    if m.closure == Closure::Explicit {
        let jq = g.sym.joint_q.clone();
        let n_tree = jq.len();
        let mut k = g.kernel("joint_positions", &jq);
        g.take_helpers(&mut k);
        let mut lines = vec![
            "Every tree joint's coordinate, the passive ones from their `follows` formulas:"
                .to_string(),
            String::new(),
        ];
        for (j, &e) in m.joints.iter().zip(&jq) {
            lines.push(format!("- `{} = {}`", j.name, g.formula(e)));
        }
        let doc = doc_lines(&lines);
        let (body, outs) = (&k.body, vector(&k.outputs));
        out.extend(quote! {
            #doc
            #[inline]
            #[allow(unused_variables)]
            pub fn joint_positions(&self, q: &#vec_n) -> ::cogdyn::nalgebra::SVector<T, #n_tree> { #body #outs }
        });
    }
    if l == 0 {
        return out;
    }
    let rows = g.sym.loop_rows.clone();
    let mut k = g.kernel("loop_residual", &rows);
    g.take_helpers(&mut k);
    let mut lines = vec![
        "Loop-closure residual `Φ(θ)`, two rows per loop joint less the redundant ones (zero when the loops are closed):"
            .to_string(),
        String::new(),
    ];
    let all_labels = loop_labels(m);
    let (kept_labels, redundant_labels): (Vec<_>, Vec<_>) =
        (all_labels.iter().enumerate()).partition(|(r, _)| !m.redundant_rows.contains(r));
    for (r, (&e, (_, label))) in rows.iter().zip(&kept_labels).enumerate() {
        lines.push(format!("- `Φ{}` ({label}) `= {}`", r + 1, g.formula(e)));
    }
    let doc = doc_lines(&lines);
    let (body, outs) = (&k.body, vector(&k.outputs));
    out.extend(quote! {
        #doc
        #[inline]
        #[allow(unused_variables)]
        pub fn loop_residual(&self, q: &#vec_n) -> ::cogdyn::nalgebra::SVector<T, #l> { #body #outs }
    });
    if m.closure != Closure::Implicit {
        return out;
    }
    let jac = g.sym.loop_jac.clone();
    let flat: Vec<NodeId> = jac.iter().flatten().copied().collect();
    let mut k = g.kernel("loop_jacobian", &flat);
    g.take_helpers(&mut k);
    let labels: Vec<String> = (1..=l).map(|r| format!("Φ{r}")).collect();
    let label_refs: Vec<&str> = labels.iter().map(|s| s.as_str()).collect();
    let mut lines = vec![
        "Constraint Jacobian `Φ_θ = ∂Φ/∂θ`:".to_string(),
        String::new(),
    ];
    lines.extend(g.table(&label_refs, &jac));
    let doc = doc_lines(&lines);
    let (body, outs) = (&k.body, matrix(l, n, &k.outputs));
    out.extend(quote! {
        #doc
        #[inline]
        #[allow(unused_variables)]
        pub fn loop_jacobian(&self, q: &#vec_n) -> ::cogdyn::nalgebra::SMatrix<T, #l, #n> { #body #outs }
    });
    let bias = g.sym.loop_bias.clone();
    let mut k = g.kernel("loop_bias", &bias);
    g.take_helpers(&mut k);
    let doc = doc_lines(&[
        "`(d/dt Φ_θ) θ̇`: with it, `Φ̈ = Φ_θ θ̈ + (d/dt Φ_θ) θ̇ = 0` gives the dependent accelerations.".to_string(),
        String::new(),
        cost_line(&k.ops),
    ]);
    let (body, outs) = (&k.body, vector(&k.outputs));
    out.extend(quote! {
        #doc
        #[inline]
        #[allow(unused_variables)]
        pub fn loop_bias(&self, q: &#vec_n, qd: &#vec_n) -> ::cogdyn::nalgebra::SVector<T, #l> { #body #outs }
    });
    let redundant = g.sym.loop_redundant.clone();
    if !redundant.is_empty() {
        let k_rows = redundant.len();
        let mut k = g.kernel("loop_redundant_residual", &redundant);
        g.take_helpers(&mut k);
        let mut lines = vec![
            "The loop rows dropped as redundant (`REDUNDANT_LOOP_ROWS`): they depend on the kept rows where".to_string(),
            "the loops close, so they vanish with them on that branch; `assemble` checks them".to_string(),
            "(`DynamicsError::RedundantRowNotClosed`).".to_string(),
            String::new(),
        ];
        for (&e, (_, label)) in redundant.iter().zip(&redundant_labels) {
            lines.push(format!("- {label} `= {}`", g.formula(e)));
        }
        lines.extend([String::new(), cost_line(&k.ops)]);
        let doc = doc_lines(&lines);
        let (body, outs) = (&k.body, vector(&k.outputs));
        out.extend(quote! {
            #doc
            #[inline]
            #[allow(unused_variables)]
            pub fn loop_redundant_residual(&self, q: &#vec_n) -> ::cogdyn::nalgebra::SVector<T, #k_rows> { #body #outs }
        });
    }
    if g.m.derivatives {
        let qs: Vec<NodeId> = g.sym.coords.iter().map(|c| c.q).collect();
        let flat = crate::derivatives::loop_bias_derivative(&mut g.sym.g, &bias, &qs);
        let mut k = g.kernel("loop_bias_derivative", &flat);
        g.take_helpers(&mut k);
        let mut lines = crate::derivatives::loop_bias_derivative_doc();
        lines.extend([String::new(), cost_line(&k.ops)]);
        let doc = doc_lines(&lines);
        let (body, outs) = (&k.body, matrix(l, n, &k.outputs));
        out.extend(quote! {
            #doc
            #[inline]
            #[allow(unused_variables)]
            pub fn loop_bias_derivative(&self, q: &#vec_n, qd: &#vec_n) -> ::cogdyn::nalgebra::SMatrix<T, #l, #n> { #body #outs }
        });
    }
    out
}

/// One sentence on the mechanism's structure and coordinates.
fn summary(g: &Gen) -> String {
    let m = g.m;
    let list = |idx: &mut dyn Iterator<Item = usize>| {
        idx.map(|j| m.joints[j].name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let all = list(&mut (0..m.joints.len()));
    let independent = list(&mut m.independent.iter().copied());
    match m.closure {
        Closure::Tree => format!(
            "A planar tree of {} links and {} joint coordinates `θ = [{all}]`.",
            m.links.len(),
            m.joints.len()
        ),
        Closure::Explicit => format!(
            "A planar mechanism of {} links with {} degrees of freedom `θ = [{independent}]`; the other \
             joints follow closed-form formulas (`joint_positions`), so every kernel is closed form in `θ`.",
            m.links.len(),
            m.dof
        ),
        Closure::Implicit => {
            let labels = loop_labels(m);
            format!(
                "A planar closed-loop mechanism of {} links and {} loop joint(s), cut into a tree with \
                 coordinates `θ = [{all}]`; {} degrees of freedom `θa = [{independent}]`. The `tree_*` \
                 kernels are the cut tree's; the loops are closed at run time (`solve`, `assemble`). {}",
                m.links.len(),
                m.loops.len(),
                m.dof,
                m.loop_rank
                    .as_ref()
                    .map_or_else(String::new, |r| crate::rank::doc_sentence(r, &labels))
            )
        }
    }
}

fn struct_docs(g: &Gen) -> Vec<String> {
    let m = g.m;
    let mut lines = vec![
        String::new(),
        "# Generated by `cog_mechanism!`".to_string(),
        String::new(),
        summary(g),
        "Each link's COG pose is `q_i = [x, y, φ]` (position of the COG and absolute angle, ground frame);"
            .to_string(),
        "`G_i = ∂q_i/∂θ`, `H = GᵀMG`, `B = Gᵀ(MĠθ̇ + b)`, `τ = Hθ̈ + B` with `M_i = diag(m, m, I)` and `b_i = [−m·g; 0]`."
            .to_string(),
        String::new(),
        "| link | mass | inertia about COG | COG (link frame) | parent joint |".to_string(),
        "|---|---|---|---|---|".to_string(),
    ];
    for (i, l) in m.links.iter().enumerate() {
        let show = |s: &crate::model::Scalar| format!("{:?}", s.eval_default(&m.params));
        lines.push(format!(
            "| `{}` | {} | {} | [{}, {}] | `{}` |",
            l.name,
            show(&l.mass),
            show(&l.inertia),
            show(&l.cog[0]),
            show(&l.cog[1]),
            m.joints[m.parent_joint[i]].name
        ));
    }
    lines.extend([
        String::new(),
        "| joint | kind | parent → child | actuated |".to_string(),
        "|---|---|---|---|".to_string(),
    ]);
    for j in &m.joints {
        let parent = j.parent.map_or("ground", |p| m.links[p].name.as_str());
        let kind = match j.kind {
            JointKind::Revolute => "revolute",
            JointKind::Prismatic { .. } => "prismatic",
        };
        lines.push(format!(
            "| `{}` | {} | `{}` → `{}` | {} |",
            j.name,
            kind,
            parent,
            m.links[j.child].name,
            if j.active { "yes" } else { "no" }
        ));
    }
    lines
}

/// Every kernel of a planar tree (or cut tree), in emission order.
fn methods(g: &mut Gen) -> TokenStream {
    let mut out = link_methods(g);
    let mut kernels = dynamics_kernels(g);
    let energies = kernels.split_off(4);
    let n = g.sym.coords.len();
    let (upper, bias) = (
        emit::outputs_of(&kernels, "mass_matrix"),
        emit::outputs_of(&kernels, "bias"),
    );
    let derivative_sources: Vec<emit::Kernel> = kernels
        .iter()
        .filter(|k| k.name == "inverse_dynamics" || k.name == "gravity_torques")
        .map(|k| emit::Kernel::new(&k.name, k.args, k.outputs.clone(), k.shape, Vec::new()))
        .collect();
    for k in kernels {
        out.extend(emit::method(g, k));
    }
    let nonzero = emit::nonzero_upper(&g.sym.g, n, &upper);
    let max_statements = g.m.max_statements;
    let (one_pass, solves) =
        emit::forward_dynamics(g, n, upper, &nonzero, bias.clone(), max_statements);
    out.extend(one_pass);
    g.real_methods.extend(solves);
    if g.m.closure != Closure::Implicit && g.m.derivatives {
        let tau = emit::outputs_of(&derivative_sources, "inverse_dynamics");
        let grav = emit::outputs_of(&derivative_sources, "gravity_torques");
        let (q, qd): (Vec<NodeId>, Vec<NodeId>) = g.sym.coords.iter().map(|c| (c.q, c.qd)).unzip();
        let q = crate::derivatives::plain_directions(&g.sym.g, &q);
        let inputs = crate::derivatives::Inputs {
            tau: &tau,
            bias: &bias,
            grav: &grav,
            q: &q,
            qd: &qd,
            coriolis: true,
            closed_form: None,
            coriolis_closed_form: None,
            nonzero: &nonzero,
            max_statements,
        };
        let (kernels, real) = crate::derivatives::emit(g, |g| &mut g.sym.g, &inputs);
        out.extend(kernels);
        g.real_methods.extend(real);
    } else if g.m.derivatives {
        // The cut tree's `∂τ/∂θ, ∂τ/∂θ̇` (`tree_…`); the closed mechanism's derivatives are
        // `cogdyn::closed::ClosedDerivatives`'s chain rule through the loops.
        let tau = emit::outputs_of(&derivative_sources, "inverse_dynamics");
        let (q, qd): (Vec<NodeId>, Vec<NodeId>) = g.sym.coords.iter().map(|c| (c.q, c.qd)).unzip();
        let q = crate::derivatives::plain_directions(&g.sym.g, &q);
        let inputs = crate::derivatives::Inputs {
            tau: &tau,
            bias: &bias,
            grav: &[],
            q: &q,
            qd: &qd,
            coriolis: false,
            closed_form: None,
            coriolis_closed_form: None,
            nonzero: &nonzero,
            max_statements,
        };
        let k = crate::derivatives::inverse_dynamics_derivatives(&mut g.sym.g, &inputs);
        out.extend(emit::method(g, k));
    }
    // The regressor of a cut tree too (`tree_regressor`): the closed mechanism's is `Eᵀ Y_tree`.
    if g.m.derivatives {
        let columns = g.sym.regressor();
        let y = (0..n)
            .flat_map(|r| columns.iter().map(move |c| c[r]))
            .collect();
        let params = g.sym.inertial_parameters(g.m);
        let layout = "`[m, m·cx, m·cy, Izz]`: mass, first moment `m·c` and the inertia about the link frame's origin (the joint that carries it; `Izz = inertia + m |cog|²`), in the link frame";
        g.regressor_params = Some(params.len());
        for k in crate::derivatives::regressor_kernels(y, params, n, layout) {
            out.extend(emit::method(g, k));
        }
    }
    for k in energies {
        out.extend(emit::method(g, k));
    }
    for k in point_kernels(g) {
        out.extend(emit::method(g, k));
    }
    out
}

/// Per-link poses, Jacobians and their derivatives (the paper's eqs. 23–35), the collecting
/// methods over all links, and the stacked `G` (eq. 8).
fn link_methods(g: &mut Gen) -> TokenStream {
    let m = g.m;
    let n = g.sym.coords.len();
    let n_links = m.links.len();
    let vec_n = emit::Backend::coordinates_type(g);
    let mut out = TokenStream::new();
    let mut calls = [Vec::new(), Vec::new(), Vec::new()];
    for (i, link) in m.links.iter().enumerate() {
        let (lname, idx) = (&link.name, i + 1);
        let pose = g.sym.poses[i];
        let jac = g.sym.jac[i].clone();
        let jac_dot = g.sym.jac_dot[i].clone();
        let mut jac_doc = vec![
            format!(
                "COG Jacobian `G_{idx} = ∂q_{idx}/∂θ` of link `{lname}` (eq. 4), `q̇_{idx} = G_{idx} θ̇`:"
            ),
            String::new(),
        ];
        jac_doc.extend(g.table(&["ẋ", "ẏ", "φ̇"], &jac));
        let mut dot_doc = vec![
            format!(
                "Time derivative `Ġ_{idx}` of link `{lname}`'s COG Jacobian (eq. 7), `q̈_{idx} = G_{idx} θ̈ + Ġ_{idx} θ̇`:"
            ),
            String::new(),
        ];
        dot_doc.extend(g.table(&["ẍ", "ÿ", "φ̈"], &jac_dot));
        let kernels = [
            emit::Kernel {
                name: format!("cog_pose_{lname}"),
                args: Args::Q,
                outputs: pose.to_vec(),
                shape: Shape::Vector(3),
                doc: vec![
                    format!(
                        "COG pose `q_{idx} = g_{idx}(θ) = [x, y, φ]` of link `{lname}` (eq. 2):"
                    ),
                    String::new(),
                    format!("- `x = {}`", g.formula(pose[0])),
                    format!("- `y = {}`", g.formula(pose[1])),
                    format!("- `φ = {}`", g.formula(pose[2])),
                ],
            },
            emit::Kernel {
                name: format!("cog_jacobian_{lname}"),
                args: Args::Q,
                outputs: jac.iter().flatten().copied().collect(),
                shape: Shape::Matrix(3, n),
                doc: jac_doc,
            },
            emit::Kernel {
                name: format!("cog_jacobian_dot_{lname}"),
                args: Args::QQd,
                outputs: jac_dot.iter().flatten().copied().collect(),
                shape: Shape::Matrix(3, n),
                doc: dot_doc,
            },
        ];
        for (k, calls) in kernels.into_iter().zip(&mut calls) {
            let f = g.fident(&k.name);
            let args = if k.args == Args::Q {
                quote!(q)
            } else {
                quote!(q, qd)
            };
            calls.push(quote!(self.#f(#args)));
            out.extend(emit::method(g, k));
        }
    }
    let [pose_calls, jac_calls, jac_dot_calls] = calls;
    let [f_cog_poses, f_cog_jacobians, f_cog_jacobian_dots] =
        ["cog_poses", "cog_jacobians", "cog_jacobian_dots"].map(|f| g.fident(f));
    out.extend(quote! {
        /// COG poses `q_i = [x, y, φ]` of every link, in `LINK_NAMES` order.
        #[inline]
        pub fn #f_cog_poses(&self, q: &#vec_n) -> [::cogdyn::nalgebra::Vector3<T>; #n_links] {
            [#(#pose_calls),*]
        }
        /// COG Jacobians `G_i` of every link, in `LINK_NAMES` order.
        #[inline]
        pub fn #f_cog_jacobians(&self, q: &#vec_n) -> [::cogdyn::nalgebra::SMatrix<T, 3, #n>; #n_links] {
            [#(#jac_calls),*]
        }
        /// Time derivatives `Ġ_i` of every link's COG Jacobian, in `LINK_NAMES` order.
        #[inline]
        pub fn #f_cog_jacobian_dots(&self, q: &#vec_n, qd: &#vec_n) -> [::cogdyn::nalgebra::SMatrix<T, 3, #n>; #n_links] {
            [#(#jac_dot_calls),*]
        }
    });
    // The stacked G of eq. (8): one kernel so that links share their parents' expressions.
    let stacked = emit::Kernel {
        name: "cog_jacobian".into(),
        args: Args::Q,
        outputs: g
            .sym
            .jac
            .iter()
            .flat_map(|rows| rows.iter().flatten().copied())
            .collect(),
        shape: Shape::Matrix(3 * n_links, n),
        doc: vec!["Stacked COG Jacobian `G = [G_1; …; G_N]` (eq. 8), `3·NUM_LINKS × DOF`.".into()],
    };
    out.extend(emit::method(g, stacked));
    out
}

/// `H` (eq. 17), `B` (eq. 18), `Gᵀb`, `τ` (eqs. 9, 13, 15), then the two energies.
fn dynamics_kernels(g: &mut Gen) -> Vec<emit::Kernel> {
    let n = g.sym.coords.len();
    // H = GᵀMG, upper triangle mirrored.
    let upper = g.sym.mass_matrix_upper();
    let full = emit::upper_triangle(n, &upper, g.sym.g.zero());
    let mut h_doc = vec![
        "Mass matrix `H(θ) = GᵀMG = Σ_i G_iᵀ M_i G_i` (eq. 17), symmetric positive definite."
            .to_string(),
        String::new(),
    ];
    for &((r, c), e) in &upper {
        h_doc.push(format!("- `H{}{} = {}`", r + 1, c + 1, g.formula(e)));
    }
    let tau = g.sym.inverse_dynamics();
    let bias = g.sym.bias(&tau);
    let grav = g.sym.gravity_torques(&tau);
    let ke = g.sym.kinetic_energy();
    let pe = g.sym.potential_energy();
    let kernel = emit::Kernel::new;
    vec![
        kernel("mass_matrix", Args::Q, full, Shape::Symmetric(n), h_doc),
        kernel(
            "bias",
            Args::QQd,
            bias,
            Shape::Coordinates,
            vec!["Bias `B(θ, θ̇) = Gᵀ(M Ġ θ̇ + b)` (eq. 18 with its missing dot): centrifugal, Coriolis and gravity terms.".into()],
        ),
        kernel(
            "gravity_torques",
            Args::Q,
            grav,
            Shape::Coordinates,
            vec!["Gravity part of the bias, `Gᵀ b` (the torques that hold the mechanism still).".into()],
        ),
        kernel(
            "inverse_dynamics",
            Args::QQdQdd,
            tau,
            Shape::Coordinates,
            vec![
                "Inverse dynamics `τ = Gᵀ F`, `F = M(G θ̈ + Ġ θ̇) + b` (eqs. 9, 13, 15).".into(),
                String::new(),
                "Computed by matrix–vector products without forming `H`. `τ_k` is the torque (revolute) or".into(),
                "force (prismatic) the joint's actuator applies to its child link; passive joints of a tree".into(),
                "are coordinates too, and their entry is the generalized force they would need.".into(),
            ],
        ),
        kernel(
            "kinetic_energy",
            Args::QQd,
            vec![ke],
            Shape::Scalar,
            vec!["Kinetic energy `T = ½ θ̇ᵀ H θ̇ = ½ Σ_i (m_i |ṗ_i|² + I_i φ̇_i²)`.".into()],
        ),
        kernel(
            "potential_energy",
            Args::Q,
            vec![pe],
            Shape::Scalar,
            vec![format!("Potential energy `V = −Σ_i m_i g·p_i = {}`.", g.formula(pe))],
        ),
    ]
}

/// Named points: position, Jacobian `J` (for `Jᵀf_e`, eq. 19) and `J̇θ̇`.
fn point_kernels(g: &mut Gen) -> Vec<emit::Kernel> {
    let n = g.sym.coords.len();
    let mut out = Vec::new();
    for p in std::mem::take(&mut g.sym.points) {
        let (pname, lname) = (&p.name, &g.m.links[p.link].name);
        let mut jac_doc = vec![
            format!(
                "Linear-velocity Jacobian `J` of point `{pname}` (link `{lname}`): `ṗ = J θ̇`; a force `f` applied there contributes `Jᵀ f` to `τ` (eq. 19)."
            ),
            String::new(),
        ];
        jac_doc.extend(g.table(&["ẋ", "ẏ"], &p.jac));
        out.push(emit::Kernel {
            name: format!("point_{pname}"),
            args: Args::Q,
            outputs: p.pos.to_vec(),
            shape: Shape::Vector(2),
            doc: vec![
                format!("Position of point `{pname}` on link `{lname}` in the ground frame:"),
                String::new(),
                format!("- `x = {}`", g.formula(p.pos[0])),
                format!("- `y = {}`", g.formula(p.pos[1])),
            ],
        });
        out.push(emit::Kernel {
            name: format!("point_jacobian_{pname}"),
            args: Args::Q,
            outputs: p.jac.iter().flatten().copied().collect(),
            shape: Shape::Matrix(2, n),
            doc: jac_doc,
        });
        out.push(emit::Kernel {
            name: format!("point_acceleration_bias_{pname}"),
            args: Args::QQd,
            outputs: p.jac_dot_qd.to_vec(),
            shape: Shape::Vector(2),
            doc: vec![format!(
                "`J̇ θ̇` of point `{pname}`: its acceleration is `p̈ = J θ̈ + J̇ θ̇`."
            )],
        });
    }
    out
}

/// After a definition error: the struct with its constructors (`new`, `Default`) and derives,
/// so that the user's `Name::new()` and field-free uses compile and only the real errors are
/// reported (as thiserror's fallback does). The kernels are not emitted: their signatures
/// depend on what failed to check.
pub fn fallback(vis: &TokenStream, name: &Ident) -> TokenStream {
    quote! {
        #[derive(Clone, Copy, Debug, PartialEq)]
        #vis struct #name<T = f64>(::core::marker::PhantomData<T>);

        impl<T> ::core::default::Default for #name<T> {
            fn default() -> Self {
                Self(::core::marker::PhantomData)
            }
        }

        impl #name<f64> {
            /// The definition has errors; see them above.
            pub fn new() -> Self {
                Self(::core::marker::PhantomData)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use quote::quote;

    /// The paper's two-link arm, as the README and the example write it.
    pub(crate) fn two_link() -> proc_macro2::TokenStream {
        quote! {
            /// Fig. 4(a).
            pub struct TwoLink;
            param g = 0.0;
            gravity: [0.0, -g];
            link link1 { mass: 1.54e-2, inertia: 1.29e-5, cog: [0.05, 0.0] }
            link link2 { mass: 1.54e-2, inertia: 1.29e-5, cog: [0.05, 0.0] }
            joint th1: revolute { parent: ground, child: link1, at: [0.0, 0.0], active }
            joint th2: revolute { parent: link1, child: link2, at: [0.10, 0.0], active }
        }
    }

    /// The generated code of the paper's arm, formatted, is checked in (`golden/two_link.rs`)
    /// so that every change to the generator shows up as a reviewable diff.
    /// Regenerate with `COGDYN_BLESS=1 cargo test -p cogdyn-macros golden`.
    #[test]
    fn golden_two_link() {
        use std::io::Write;
        use std::process::{Command, Stdio};
        let code = crate::expand(two_link()).to_string();
        let mut fmt = Command::new("rustfmt")
            .args(["--edition", "2024", "--emit", "stdout"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .expect("rustfmt is part of the pinned toolchain (rust-toolchain.toml)");
        fmt.stdin
            .take()
            .unwrap()
            .write_all(code.as_bytes())
            .unwrap();
        let out = fmt.wait_with_output().unwrap();
        assert!(out.status.success(), "rustfmt failed on the generated code");
        let header = "// @generated by `codegen::tests::golden_two_link`: do not edit.\n\
                      // The expansion of the paper's two-link arm; regenerate with\n\
                      // `COGDYN_BLESS=1 cargo test -p cogdyn-macros golden`.\n\n";
        let got = format!("{header}{}", String::from_utf8(out.stdout).unwrap());
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/golden/two_link.rs");
        if std::env::var_os("COGDYN_BLESS").is_some() {
            std::fs::write(path, &got).unwrap();
        }
        let want = std::fs::read_to_string(path).unwrap_or_default();
        assert!(
            got == want,
            "generated code changed; review and bless with COGDYN_BLESS=1 (see {path})"
        );
    }
}

#[cfg(test)]
mod chain_ops {
    /// Inverse-dynamics cost of n-link planar chains stays linear-ish in n: parent-first kept
    /// sums, second time derivatives for `q̈_i` and the backward accumulation of `Σ G_iᵀ F_i`.
    /// Measured when this was written (total arithmetic): 82, 205, 424 for n = 2, 4, 7; the
    /// flattened `G θ̈ + Ġ θ̇` with `Σ G_iᵀ F_i` cost 82, 280, 857.
    #[test]
    fn chain_inverse_dynamics_cost() {
        for (n, budget) in [(2usize, 90), (4, 230), (7, 470)] {
            let mut body = String::from("pub struct Chain; gravity: [0.0, -9.81];");
            for i in 1..=n {
                body += &format!("link l{i} {{ mass: 1.0, inertia: 0.01, cog: [0.1, 0.01] }}");
                let parent = if i == 1 {
                    "ground".to_string()
                } else {
                    format!("l{}", i - 1)
                };
                body += &format!(
                    "joint th{i}: revolute {{ parent: {parent}, child: l{i}, at: [0.2, 0.0], active }}"
                );
            }
            let def: crate::ast::Definition = syn::parse_str(&body).unwrap();
            let m = crate::check::check(&def).unwrap();
            let names = super::Names::new(&m);
            let mut sym = crate::dynamics::Symbolic::build(&m, &names);
            let tau = sym.inverse_dynamics();
            let opts = crate::sym::EmitOptions {
                scalar: quote::quote!(T),
                max_stmts: 800,
                helper_prefix: "__x".into(),
                call_prefix: quote::quote!(Self::),
            };
            let ops = crate::sym::emit(&sym.g, &tau, &opts).ops;
            eprintln!("chain {n}: inverse_dynamics {ops:?}");
            assert_eq!(ops.trig, n, "one sin_cos per absolute angle");
            assert!(ops.add + ops.mul + ops.div <= budget, "chain {n}: {ops:?}");
        }
    }
}

#[cfg(test)]
mod split_tests {
    /// `#[cogdyn(max_statements = N)]` makes the emitter split kernels into helpers, and the
    /// attribute itself does not reach the generated struct.
    #[test]
    fn small_statement_limit_emits_helpers() {
        let src: proc_macro2::TokenStream = quote::quote! {
            #[cogdyn(max_statements = 3)]
            pub struct Arm;
            link a { mass: 1.0, inertia: 0.01, cog: [0.1, 0.0] }
            link b { mass: 1.0, inertia: 0.01, cog: [0.1, 0.0] }
            joint j1: revolute { parent: ground, child: a, active }
            joint j2: revolute { parent: a, child: b, at: [0.2, 0.0], active }
        };
        let out = crate::expand(src).to_string();
        assert!(
            out.contains("__inverse_dynamics_part1"),
            "no helper emitted"
        );
        assert!(!out.contains("cogdyn (max_statements"), "attribute leaked");
        let whole = crate::expand(super::tests::two_link()).to_string();
        assert!(
            !whole.contains("_part1"),
            "the default limit splits nothing here"
        );
    }
}
