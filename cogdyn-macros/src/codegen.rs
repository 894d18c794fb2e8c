//! Emission of the generated struct, its methods and its `Mechanism` impl.
//!
//! Every method is one straight-line kernel: inputs bound to named locals (`th1`, `dth1`, …),
//! CSE'd temporaries (`s1`, `c12`, `t3`, …) from [`crate::sym::emit`], and the result built in
//! place. No loops over links, no heap; kernels longer than [`MAX_STMTS`] are split into helper
//! functions by the emitter.

use proc_macro2::{Ident, Span, TokenStream};
use quote::{format_ident, quote};

use crate::ast::Definition;
use crate::dynamics::Symbolic;
use crate::model::{JointKind, Mechanism};
use crate::sym::{self, EmitOptions, NodeId, OpCount};

/// Statements per generated function before the emitter splits it (the brief's ~1,000 limit,
/// with margin: rustc's stack and compile time grow badly beyond it).
const MAX_STMTS: usize = 800;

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
    matches!(chars.next(), Some('t' | 's' | 'c'))
        && !chars.as_str().is_empty()
        && chars
            .as_str()
            .chars()
            .all(|c| c.is_ascii_digit() || c == '_')
}

/// Names the kernels use for their own arguments and locals.
fn is_reserved(name: &str) -> bool {
    matches!(
        name,
        "q" | "qd" | "qdd" | "tau" | "h" | "b" | "T" | "self" | "Self"
    )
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
}

impl Gen<'_> {
    /// Emits `outputs` as one straight-line kernel; binds only the inputs it reads.
    fn kernel(&mut self, fn_name: &str, outputs: &[NodeId]) -> Kernel {
        let opts = EmitOptions {
            scalar: quote!(T),
            max_stmts: MAX_STMTS,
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
                (c.q, "q", &self.names.q[k]),
                (c.qd, "qd", &self.names.qd[k]),
                (c.qdd, "qdd", &self.names.qdd[k]),
            ] {
                if used.contains(&node) {
                    let (local, arg) = (ident(name), ident(arg));
                    prologue.push(quote!(let #local = #arg[#k];));
                }
            }
        }
        for (p, name) in self.sym.params.iter().zip(&self.names.params) {
            if used.contains(p) {
                let local = ident(name);
                prologue.push(quote!(let #local = self.#local;));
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

fn doc_lines(lines: &[String]) -> TokenStream {
    let lines = lines.iter().map(|l| format!(" {l}"));
    quote!(#(#[doc = #lines])*)
}

fn cost_line(ops: &OpCount) -> String {
    format!(
        "Cost: {} additions, {} multiplications, {} divisions, {} trigonometric and {} square-root calls.",
        ops.add, ops.mul, ops.div, ops.trig, ops.sqrt
    )
}

/// `SMatrix<T, R, C>` built from row-major outputs.
fn matrix(rows: usize, cols: usize, outs: &[TokenStream]) -> TokenStream {
    let columns = (0..cols).map(|c| {
        let col = (0..rows).map(|r| &outs[r * cols + c]);
        quote!([#(#col),*])
    });
    quote!(::cogdyn::nalgebra::SMatrix::<T, #rows, #cols>::from_array_storage(
        ::cogdyn::nalgebra::ArrayStorage([#(#columns),*])
    ))
}

fn vector(outs: &[TokenStream]) -> TokenStream {
    matrix(outs.len(), 1, outs)
}

/// Generates the struct and its impls for a checked mechanism.
pub fn generate(m: &Mechanism) -> TokenStream {
    let names = Names::new(m);
    let sym = Symbolic::build(m, &names);
    let mut gen_ = Gen {
        m,
        sym,
        names,
        helpers: Vec::new(),
        costs: Vec::new(),
    };
    let methods = methods(&mut gen_);
    let name = ident(&m.name);
    let vis = &m.vis;
    let attrs = &m.attrs;
    let n = m.joints.len();
    let n_links = m.links.len();

    let struct_doc = doc_lines(&struct_docs(&gen_));
    let fields = m.params.iter().zip(&gen_.names.params).map(|(p, rust)| {
        let f = ident(rust);
        let docs = p.docs.iter().map(|d| d.as_str());
        let default = format!(" Default: `{:?}`.", p.default);
        quote!(#(#[doc = #docs])* #[doc = ""] #[doc = #default] pub #f: T,)
    });
    let field_defaults = m.params.iter().zip(&gen_.names.params).map(|(p, rust)| {
        let f = ident(rust);
        let v = p.default;
        quote!(#f: T::lit(#v),)
    });
    let (phantom_field, phantom_default) = if m.params.is_empty() {
        (
            quote!(_scalar: ::core::marker::PhantomData<T>,),
            quote!(_scalar: ::core::marker::PhantomData,),
        )
    } else {
        (quote!(), quote!())
    };
    let joint_names = m.joints.iter().map(|j| j.name.as_str());
    let link_names = m.links.iter().map(|l| l.name.as_str());
    let active = m.joints.iter().map(|j| j.active);
    let helpers = &gen_.helpers;
    let cost_entries = gen_.costs.iter().map(|(f, o)| {
        let (a, mu, d, t, s) = (o.add, o.mul, o.div, o.trig, o.sqrt);
        quote!(::cogdyn::OpCount { function: #f, add: #a, mul: #mu, div: #d, trig: #t, sqrt: #s })
    });
    let n_costs = gen_.costs.len();

    quote! {
        #attrs
        #struct_doc
        #[derive(Clone, Copy, Debug, PartialEq)]
        #vis struct #name<T = f64> {
            #(#fields)*
            #phantom_field
        }

        impl<T: ::cogdyn::Real> ::core::default::Default for #name<T> {
            /// Every parameter at its declared default.
            fn default() -> Self {
                Self { #(#field_defaults)* #phantom_default }
            }
        }

        impl #name<f64> {
            /// The mechanism in `f64` with every parameter at its default.
            pub fn new() -> Self {
                Self::default()
            }
        }

        #[allow(clippy::too_many_arguments, clippy::neg_multiply, clippy::possible_missing_comma)]
        impl<T: ::cogdyn::Real> #name<T> {
            /// Number of joint coordinates `θ` (one per joint, declaration order).
            pub const DOF: usize = #n;
            /// Number of moving links (rows of `G` are `3 × NUM_LINKS`).
            pub const NUM_LINKS: usize = #n_links;
            /// Joint (coordinate) names, in the order of `θ`.
            pub const JOINT_NAMES: [&'static str; #n] = [#(#joint_names),*];
            /// Link names, in the order of the stacked `G`.
            pub const LINK_NAMES: [&'static str; #n_links] = [#(#link_names),*];
            /// Which joints are actuated.
            pub const ACTIVE: [bool; #n] = [#(#active),*];
            /// Operation counts of every generated kernel (what the emitted code executes).
            pub const OPERATION_COUNTS: [::cogdyn::OpCount; #n_costs] = [#(#cost_entries),*];

            #methods
            #(#helpers)*
        }

        impl<T: ::cogdyn::Real> ::cogdyn::Mechanism<T, #n> for #name<T> {
            const JOINT_NAMES: [&'static str; #n] = Self::JOINT_NAMES;
            #[inline]
            fn mass_matrix(&self, q: &::cogdyn::nalgebra::SVector<T, #n>) -> ::cogdyn::nalgebra::SMatrix<T, #n, #n> {
                #name::mass_matrix(self, q)
            }
            #[inline]
            fn bias(&self, q: &::cogdyn::nalgebra::SVector<T, #n>, qd: &::cogdyn::nalgebra::SVector<T, #n>) -> ::cogdyn::nalgebra::SVector<T, #n> {
                #name::bias(self, q, qd)
            }
            #[inline]
            fn gravity_torques(&self, q: &::cogdyn::nalgebra::SVector<T, #n>) -> ::cogdyn::nalgebra::SVector<T, #n> {
                #name::gravity_torques(self, q)
            }
            #[inline]
            fn inverse_dynamics(&self, q: &::cogdyn::nalgebra::SVector<T, #n>, qd: &::cogdyn::nalgebra::SVector<T, #n>, qdd: &::cogdyn::nalgebra::SVector<T, #n>) -> ::cogdyn::nalgebra::SVector<T, #n> {
                #name::inverse_dynamics(self, q, qd, qdd)
            }
            #[inline]
            fn forward_dynamics(&self, q: &::cogdyn::nalgebra::SVector<T, #n>, qd: &::cogdyn::nalgebra::SVector<T, #n>, tau: &::cogdyn::nalgebra::SVector<T, #n>) -> ::core::result::Result<::cogdyn::nalgebra::SVector<T, #n>, ::cogdyn::DynamicsError> {
                #name::forward_dynamics(self, q, qd, tau)
            }
            #[inline]
            fn kinetic_energy(&self, q: &::cogdyn::nalgebra::SVector<T, #n>, qd: &::cogdyn::nalgebra::SVector<T, #n>) -> T {
                #name::kinetic_energy(self, q, qd)
            }
            #[inline]
            fn potential_energy(&self, q: &::cogdyn::nalgebra::SVector<T, #n>) -> T {
                #name::potential_energy(self, q)
            }
        }
    }
}

fn struct_docs(g: &Gen) -> Vec<String> {
    let m = g.m;
    let mut lines = vec![
        String::new(),
        "# Generated by `cog_mechanism!`".to_string(),
        String::new(),
        format!(
            "A planar tree of {} links and {} joint coordinates `θ = [{}]`.",
            m.links.len(),
            m.joints.len(),
            m.joints
                .iter()
                .map(|j| j.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ),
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

fn methods(g: &mut Gen) -> TokenStream {
    let m = g.m;
    let n = m.joints.len();
    let n_links = m.links.len();
    let vec_n = quote!(::cogdyn::nalgebra::SVector<T, #n>);
    let mut out = TokenStream::new();

    // Per-link poses, Jacobians and their derivatives: the paper's eqs. (23)–(35).
    let mut pose_calls = Vec::new();
    let mut jac_calls = Vec::new();
    let mut jac_dot_calls = Vec::new();
    for (i, link) in m.links.iter().enumerate() {
        let lname = &link.name;
        let idx = i + 1;

        let pose = g.sym.poses[i];
        let mut k = g.kernel(&format!("cog_pose_{lname}"), &pose);
        g.take_helpers(&mut k);
        let doc = doc_lines(&[
            format!("COG pose `q_{idx} = g_{idx}(θ) = [x, y, φ]` of link `{lname}` (eq. 2):"),
            String::new(),
            format!("- `x = {}`", g.formula(pose[0])),
            format!("- `y = {}`", g.formula(pose[1])),
            format!("- `φ = {}`", g.formula(pose[2])),
            String::new(),
            cost_line(&k.ops),
        ]);
        let f = format_ident!("cog_pose_{}", lname);
        let (body, outs) = (&k.body, vector(&k.outputs));
        out.extend(quote! {
            #doc
            #[inline]
            #[allow(unused_variables)]
            pub fn #f(&self, q: &#vec_n) -> ::cogdyn::nalgebra::Vector3<T> { #body #outs }
        });
        pose_calls.push(quote!(self.#f(q)));

        let rows = g.sym.jac[i].clone();
        let flat: Vec<NodeId> = rows.iter().flatten().copied().collect();
        let mut k = g.kernel(&format!("cog_jacobian_{lname}"), &flat);
        g.take_helpers(&mut k);
        let mut lines = vec![
            format!(
                "COG Jacobian `G_{idx} = ∂q_{idx}/∂θ` of link `{lname}` (eq. 4), `q̇_{idx} = G_{idx} θ̇`:"
            ),
            String::new(),
        ];
        lines.extend(g.table(&["ẋ", "ẏ", "φ̇"], &rows));
        lines.extend([String::new(), cost_line(&k.ops)]);
        let doc = doc_lines(&lines);
        let f = format_ident!("cog_jacobian_{}", lname);
        let (body, outs) = (&k.body, matrix(3, n, &k.outputs));
        out.extend(quote! {
            #doc
            #[inline]
            #[allow(unused_variables)]
            pub fn #f(&self, q: &#vec_n) -> ::cogdyn::nalgebra::SMatrix<T, 3, #n> { #body #outs }
        });
        jac_calls.push(quote!(self.#f(q)));

        let rows = g.sym.jac_dot[i].clone();
        let flat: Vec<NodeId> = rows.iter().flatten().copied().collect();
        let mut k = g.kernel(&format!("cog_jacobian_dot_{lname}"), &flat);
        g.take_helpers(&mut k);
        let mut lines = vec![
            format!(
                "Time derivative `Ġ_{idx}` of link `{lname}`'s COG Jacobian (eq. 7), `q̈_{idx} = G_{idx} θ̈ + Ġ_{idx} θ̇`:"
            ),
            String::new(),
        ];
        lines.extend(g.table(&["ẍ", "ÿ", "φ̈"], &rows));
        lines.extend([String::new(), cost_line(&k.ops)]);
        let doc = doc_lines(&lines);
        let f = format_ident!("cog_jacobian_dot_{}", lname);
        let (body, outs) = (&k.body, matrix(3, n, &k.outputs));
        out.extend(quote! {
            #doc
            #[inline]
            #[allow(unused_variables)]
            pub fn #f(&self, q: &#vec_n, qd: &#vec_n) -> ::cogdyn::nalgebra::SMatrix<T, 3, #n> { #body #outs }
        });
        jac_dot_calls.push(quote!(self.#f(q, qd)));
    }

    out.extend(quote! {
        /// COG poses `q_i = [x, y, φ]` of every link, in `LINK_NAMES` order.
        #[inline]
        pub fn cog_poses(&self, q: &#vec_n) -> [::cogdyn::nalgebra::Vector3<T>; #n_links] {
            [#(#pose_calls),*]
        }
        /// COG Jacobians `G_i` of every link, in `LINK_NAMES` order.
        #[inline]
        pub fn cog_jacobians(&self, q: &#vec_n) -> [::cogdyn::nalgebra::SMatrix<T, 3, #n>; #n_links] {
            [#(#jac_calls),*]
        }
        /// Time derivatives `Ġ_i` of every link's COG Jacobian, in `LINK_NAMES` order.
        #[inline]
        pub fn cog_jacobian_dots(&self, q: &#vec_n, qd: &#vec_n) -> [::cogdyn::nalgebra::SMatrix<T, 3, #n>; #n_links] {
            [#(#jac_dot_calls),*]
        }
    });

    // The stacked G of eq. (8): one kernel so that links share their parents' expressions.
    let rows_total = 3 * n_links;
    let flat: Vec<NodeId> = g
        .sym
        .jac
        .clone()
        .iter()
        .flat_map(|rows| rows.iter().flatten().copied())
        .collect();
    let mut k = g.kernel("cog_jacobian", &flat);
    g.take_helpers(&mut k);
    let doc = doc_lines(&[
        "Stacked COG Jacobian `G = [G_1; …; G_N]` (eq. 8), `3·NUM_LINKS × DOF`.".to_string(),
        String::new(),
        cost_line(&k.ops),
    ]);
    let (body, outs) = (&k.body, matrix(rows_total, n, &k.outputs));
    out.extend(quote! {
        #doc
        #[inline]
        #[allow(unused_variables)]
        pub fn cog_jacobian(&self, q: &#vec_n) -> ::cogdyn::nalgebra::SMatrix<T, #rows_total, #n> { #body #outs }
    });

    // H = GᵀMG (eq. 17), upper triangle mirrored.
    let upper = g.sym.mass_matrix_upper();
    let nodes: Vec<NodeId> = upper.iter().map(|&(_, e)| e).collect();
    let mut k = g.kernel("mass_matrix", &nodes);
    g.take_helpers(&mut k);
    let mut full = vec![quote!(); n * n];
    for (((r, c), _), o) in upper.iter().zip(&k.outputs) {
        full[r * n + c] = o.clone();
        full[c * n + r] = o.clone();
    }
    let mut lines = vec![
        "Mass matrix `H(θ) = GᵀMG = Σ_i G_iᵀ M_i G_i` (eq. 17), symmetric positive definite."
            .to_string(),
        String::new(),
    ];
    for ((r, c), e) in &upper {
        lines.push(format!("- `H{}{} = {}`", r + 1, c + 1, g.formula(*e)));
    }
    lines.extend([String::new(), cost_line(&k.ops)]);
    let doc = doc_lines(&lines);
    let (body, outs) = (&k.body, matrix(n, n, &full));
    out.extend(quote! {
        #doc
        #[inline]
        #[allow(unused_variables)]
        pub fn mass_matrix(&self, q: &#vec_n) -> ::cogdyn::nalgebra::SMatrix<T, #n, #n> { #body #outs }
    });

    // B = Gᵀ(MĠθ̇ + b) (eq. 18).
    let bias = g.sym.bias();
    let mut k = g.kernel("bias", &bias);
    g.take_helpers(&mut k);
    let doc = doc_lines(&[
        "Bias `B(θ, θ̇) = Gᵀ(M Ġ θ̇ + b)` (eq. 18 with its missing dot): centrifugal, Coriolis and gravity terms.".to_string(),
        String::new(),
        cost_line(&k.ops),
    ]);
    let (body, outs) = (&k.body, vector(&k.outputs));
    out.extend(quote! {
        #doc
        #[inline]
        #[allow(unused_variables)]
        pub fn bias(&self, q: &#vec_n, qd: &#vec_n) -> #vec_n { #body #outs }
    });

    let grav = g.sym.gravity_torques();
    let mut k = g.kernel("gravity_torques", &grav);
    g.take_helpers(&mut k);
    let doc = doc_lines(&[
        "Gravity part of the bias, `Gᵀ b` (the torques that hold the mechanism still).".to_string(),
        String::new(),
        cost_line(&k.ops),
    ]);
    let (body, outs) = (&k.body, vector(&k.outputs));
    out.extend(quote! {
        #doc
        #[inline]
        #[allow(unused_variables)]
        pub fn gravity_torques(&self, q: &#vec_n) -> #vec_n { #body #outs }
    });

    // τ = Gᵀ(M(Gθ̈ + Ġθ̇) + b) (eqs. 9, 13, 15), matrix–vector, without forming H.
    let tau = g.sym.inverse_dynamics();
    let mut k = g.kernel("inverse_dynamics", &tau);
    g.take_helpers(&mut k);
    let doc = doc_lines(&[
        "Inverse dynamics `τ = Gᵀ F`, `F = M(G θ̈ + Ġ θ̇) + b` (eqs. 9, 13, 15).".to_string(),
        String::new(),
        "Computed by matrix–vector products without forming `H`. `τ_k` is the torque (revolute) or"
            .to_string(),
        "force (prismatic) the joint's actuator applies to its child link; passive joints of a tree"
            .to_string(),
        "are coordinates too, and their entry is the generalized force they would need.".to_string(),
        String::new(),
        cost_line(&k.ops),
    ]);
    let (body, outs) = (&k.body, vector(&k.outputs));
    out.extend(quote! {
        #doc
        #[inline]
        #[allow(unused_variables)]
        pub fn inverse_dynamics(&self, q: &#vec_n, qd: &#vec_n, qdd: &#vec_n) -> #vec_n { #body #outs }
    });

    out.extend(quote! {
        /// Forward dynamics `θ̈ = H⁻¹(τ − B)` (eq. 20), by a Cholesky factorisation of `H` (no inverse).
        ///
        /// # Errors
        /// [`DynamicsError::NotPositiveDefinite`](::cogdyn::DynamicsError) when `H` is not
        /// positive definite (e.g. a non-physical parameter set at run time).
        #[inline]
        pub fn forward_dynamics(&self, q: &#vec_n, qd: &#vec_n, tau: &#vec_n)
            -> ::core::result::Result<#vec_n, ::cogdyn::DynamicsError>
        {
            let h = self.mass_matrix(q);
            let rhs = tau - self.bias(q, qd);
            ::cogdyn::solve_spd(&h, &rhs)
        }
    });

    let ke = g.sym.kinetic_energy();
    let mut k = g.kernel("kinetic_energy", &[ke]);
    g.take_helpers(&mut k);
    let doc = doc_lines(&[
        "Kinetic energy `T = ½ θ̇ᵀ H θ̇ = ½ Σ_i (m_i |ṗ_i|² + I_i φ̇_i²)`.".to_string(),
        String::new(),
        cost_line(&k.ops),
    ]);
    let (body, o) = (&k.body, &k.outputs[0]);
    out.extend(quote! {
        #doc
        #[inline]
        #[allow(unused_variables)]
        pub fn kinetic_energy(&self, q: &#vec_n, qd: &#vec_n) -> T { #body #o }
    });

    let pe = g.sym.potential_energy();
    let mut k = g.kernel("potential_energy", &[pe]);
    g.take_helpers(&mut k);
    let doc = doc_lines(&[
        format!("Potential energy `V = −Σ_i m_i g·p_i = {}`.", g.formula(pe)),
        String::new(),
        cost_line(&k.ops),
    ]);
    let (body, o) = (&k.body, &k.outputs[0]);
    out.extend(quote! {
        #doc
        #[inline]
        #[allow(unused_variables)]
        pub fn potential_energy(&self, q: &#vec_n) -> T { #body #o }
    });

    // Named points: position, Jacobian J (for Jᵀf_e, eq. 19) and J̇θ̇.
    for p in std::mem::take(&mut g.sym.points) {
        let (link, pname, pos, jac, jdq) = (p.link, p.name, p.pos, p.jac, p.jac_dot_qd);
        let lname = &m.links[link].name;
        let mut k = g.kernel(&format!("point_{pname}"), &pos);
        g.take_helpers(&mut k);
        let doc = doc_lines(&[
            format!("Position of point `{pname}` on link `{lname}` in the ground frame:"),
            String::new(),
            format!("- `x = {}`", g.formula(pos[0])),
            format!("- `y = {}`", g.formula(pos[1])),
        ]);
        let f = format_ident!("point_{}", pname);
        let (body, outs) = (&k.body, vector(&k.outputs));
        out.extend(quote! {
            #doc
            #[inline]
            #[allow(unused_variables)]
            pub fn #f(&self, q: &#vec_n) -> ::cogdyn::nalgebra::Vector2<T> { #body #outs }
        });

        let flat: Vec<NodeId> = jac.iter().flatten().copied().collect();
        let mut k = g.kernel(&format!("point_jacobian_{pname}"), &flat);
        g.take_helpers(&mut k);
        let mut lines = vec![
            format!(
                "Linear-velocity Jacobian `J` of point `{pname}` (link `{lname}`): `ṗ = J θ̇`; a force `f` applied there contributes `Jᵀ f` to `τ` (eq. 19)."
            ),
            String::new(),
        ];
        lines.extend(g.table(&["ẋ", "ẏ"], &jac));
        let doc = doc_lines(&lines);
        let f = format_ident!("point_jacobian_{}", pname);
        let (body, outs) = (&k.body, matrix(2, n, &k.outputs));
        out.extend(quote! {
            #doc
            #[inline]
            #[allow(unused_variables)]
            pub fn #f(&self, q: &#vec_n) -> ::cogdyn::nalgebra::SMatrix<T, 2, #n> { #body #outs }
        });

        let mut k = g.kernel(&format!("point_acceleration_bias_{pname}"), &jdq);
        g.take_helpers(&mut k);
        let f = format_ident!("point_acceleration_bias_{}", pname);
        let doc = format!(" `J̇ θ̇` of point `{pname}`: its acceleration is `p̈ = J θ̈ + J̇ θ̇`.");
        let (body, outs) = (&k.body, vector(&k.outputs));
        out.extend(quote! {
            #[doc = #doc]
            #[inline]
            #[allow(unused_variables)]
            pub fn #f(&self, q: &#vec_n, qd: &#vec_n) -> ::cogdyn::nalgebra::Vector2<T> { #body #outs }
        });
    }
    out
}

/// After an error: the struct alone, so that uses of it do not add a cascade of errors.
pub fn fallback(def: &Definition) -> TokenStream {
    let (vis, name) = (&def.vis, &def.name);
    quote! {
        #vis struct #name<T = f64>(::core::marker::PhantomData<T>);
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

    #[test]
    fn dump_two_link() {
        let out = crate::expand(two_link());
        if let Ok(path) = std::env::var("COGDYN_DUMP") {
            std::fs::write(path, out.to_string()).unwrap();
        }
    }
}
