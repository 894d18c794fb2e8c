//! The one emitter of generated methods, for both kinematics back ends.
//!
//! A generated kernel is a row of a table: its name, its inputs, the symbolic outputs, the
//! shape of its result and its doc lines ([`Kernel`]). [`method`] turns a row into a documented
//! straight-line `pub fn`: the back end binds the inputs the outputs read and emits the CSE'd
//! body ([`Backend::body`]); the doc gets the operation count of what the body executes; the
//! result is assembled in place. Methods that only combine other methods (`cog_poses`,
//! `forward_dynamics`) are written by the back ends themselves.

use proc_macro2::{Ident, TokenStream};
use quote::quote;

use crate::model::Param;
use crate::sym::{NodeId, OpCount};

/// The inputs of a kernel, after `&self`: the coordinates and their derivatives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Args {
    /// None (constants of the mechanism and its parameters).
    None,
    /// `q`.
    Q,
    /// `q, qd`.
    QQd,
    /// `q, qd, qdd`.
    QQdQdd,
}

/// The result of a kernel, assembled from its outputs (row-major for matrices).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// One scalar `T`.
    Scalar,
    /// A column vector of this length (`Vector2<T>` … `Vector6<T>` where nalgebra names it).
    Vector(usize),
    /// A vector over the coordinates (`SVector<T, N>`, as the arguments): `τ`, `B`, ….
    Coordinates,
    /// A matrix `rows × cols`.
    Matrix(usize, usize),
    /// Two `n × n` matrices `(A, B)`, `A`'s entries first (each row-major), from one body.
    MatrixPair(usize),
    /// A symmetric `n × n` matrix from its upper triangle, row by row (`(0,0), (0,1), …,
    /// (1,1), …`): each entry is computed once, and an off-diagonal one bound to a local
    /// `h{r}{c}` (1-based) that both of its places read, so the code executes what is counted.
    Symmetric(usize),
    /// `(H, v)`: a [`Shape::Symmetric`] `n × n` matrix (its upper triangle first) and a
    /// [`Shape::Coordinates`] vector, from one body so that both share their kinematics.
    SymmetricAndCoordinates(usize),
    /// `[item; count]` of `rows × cols` items (one per body, say), each a vector when `cols` is 1.
    Array {
        count: usize,
        rows: usize,
        cols: usize,
    },
}

/// One generated kernel: a row of the emission table.
pub struct Kernel {
    /// The method's name (a back end may prefix it, e.g. `tree_` for a cut tree).
    pub name: String,
    pub args: Args,
    /// The symbolic outputs, row-major; as many as `shape` holds.
    pub outputs: Vec<NodeId>,
    pub shape: Shape,
    /// Doc lines (the formulas); the cost line is added by [`method`].
    pub doc: Vec<String>,
}

impl Kernel {
    pub fn new(
        name: &str,
        args: Args,
        outputs: Vec<NodeId>,
        shape: Shape,
        doc: Vec<String>,
    ) -> Self {
        Kernel {
            name: name.into(),
            args,
            outputs,
            shape,
            doc,
        }
    }
}

/// What a kinematics back end provides to the emitter.
pub trait Backend {
    /// The straight-line body computing `outputs` (inputs bound, temporaries CSE'd; helper
    /// functions of a split body are kept by the back end), one expression per output, and
    /// the operations the body executes.
    fn body(
        &mut self,
        fn_name: &str,
        outputs: &[NodeId],
    ) -> (TokenStream, Vec<TokenStream>, OpCount);

    /// The identifier of method `name` (with the back end's prefix, if any).
    fn fn_ident(&self, name: &str) -> Ident;

    /// The type of the coordinate vectors, `SVector<T, N>` (velocities, accelerations and
    /// generalized forces: `N = nv`).
    fn coordinates_type(&self) -> TokenStream;

    /// The type of the configuration `q`: the coordinates' (`nq = nv`), or `SVector<T, NQ>`
    /// for a floating base (position and unit quaternion: `nq = nv + 1`).
    fn configuration_type(&self) -> TokenStream {
        self.coordinates_type()
    }

    /// Adds a method that is not a kernel of the symbolic engine to the cost table.
    fn record_cost(&mut self, function: String, ops: OpCount);
}

/// Emits one kernel as a `pub fn` of the generated `impl`.
pub fn method(b: &mut impl Backend, k: Kernel) -> TokenStream {
    let f = b.fn_ident(&k.name);
    let (body, outs, ops) = b.body(&f.to_string(), &k.outputs);
    let mut doc = k.doc;
    if !doc.is_empty() {
        doc.push(String::new());
    }
    doc.push(cost_line(&ops));
    let doc = doc_lines(&doc);
    let vec_n = b.coordinates_type();
    let vec_q = b.configuration_type();
    let args = match k.args {
        Args::None => quote!(),
        Args::Q => quote!(, q: &#vec_q),
        Args::QQd => quote!(, q: &#vec_q, qd: &#vec_n),
        Args::QQdQdd => quote!(, q: &#vec_q, qd: &#vec_n, qdd: &#vec_n),
    };
    let mut body = body;
    let (ret, result) = match k.shape {
        Shape::Scalar => {
            let x = outs.first().cloned().unwrap_or_else(|| quote!(T::lit(0.0)));
            (quote!(T), x)
        }
        Shape::Vector(n) => (vector_type(n), vector(&outs)),
        Shape::Coordinates => (vec_n.clone(), vector(&outs)),
        Shape::Matrix(r, c) => (
            quote!(::cogdyn::nalgebra::SMatrix<T, #r, #c>),
            matrix(r, c, &outs),
        ),
        Shape::MatrixPair(n) => {
            let (a, c) = outs.split_at(n * n);
            let (a, c) = (matrix(n, n, a), matrix(n, n, c));
            (
                quote!((::cogdyn::nalgebra::SMatrix<T, #n, #n>, ::cogdyn::nalgebra::SMatrix<T, #n, #n>)),
                quote!((#a, #c)),
            )
        }
        Shape::Symmetric(n) => (
            quote!(::cogdyn::nalgebra::SMatrix<T, #n, #n>),
            symmetric(n, &outs, &mut body),
        ),
        Shape::SymmetricAndCoordinates(n) => {
            let split = n * (n + 1) / 2;
            let h = symmetric(n, &outs[..split], &mut body);
            let v = vector(&outs[split..]);
            (
                quote!((::cogdyn::nalgebra::SMatrix<T, #n, #n>, #vec_n)),
                quote!((#h, #v)),
            )
        }
        Shape::Array { count, rows, cols } => {
            let item = if cols == 1 {
                vector_type(rows)
            } else if (rows, cols) == (3, 3) {
                quote!(::cogdyn::nalgebra::Matrix3<T>)
            } else {
                quote!(::cogdyn::nalgebra::SMatrix<T, #rows, #cols>)
            };
            let items = outs.chunks(rows * cols).map(|c| matrix(rows, cols, c));
            (quote!([#item; #count]), quote!([#(#items),*]))
        }
    };
    quote! {
        #doc
        #[inline]
        #[allow(unused_variables)]
        pub fn #f(&self #args) -> #ret { #body #result }
    }
}

/// A symmetric matrix from its upper triangle, row by row: an off-diagonal entry that is more
/// than a name or a literal is bound once to `h{r}{c}` (1-based) in `body`, which both of its
/// places read, so that the code executes what is counted.
fn symmetric(n: usize, upper: &[TokenStream], body: &mut TokenStream) -> TokenStream {
    let mut full = vec![quote!(T::lit(0.0)); n * n];
    let mut it = upper.iter();
    for r in 0..n {
        for c in r..n {
            let Some(o) = it.next() else { break };
            let single = o.clone().into_iter().count() == 1;
            let e = if r == c || single || o.to_string().starts_with("T :: lit") {
                o.clone()
            } else {
                let h = quote::format_ident!("h{}{}", r + 1, c + 1);
                body.extend(quote!(let #h = #o;));
                quote!(#h)
            };
            full[r * n + c] = e.clone();
            full[c * n + r] = e;
        }
    }
    matrix(n, n, &full)
}

/// `Vector2<T>` … `Vector6<T>` where nalgebra names them, `SVector<T, n>` otherwise.
pub fn vector_type(n: usize) -> TokenStream {
    match n {
        2 => quote!(::cogdyn::nalgebra::Vector2<T>),
        3 => quote!(::cogdyn::nalgebra::Vector3<T>),
        4 => quote!(::cogdyn::nalgebra::Vector4<T>),
        5 => quote!(::cogdyn::nalgebra::Vector5<T>),
        6 => quote!(::cogdyn::nalgebra::Vector6<T>),
        _ => quote!(::cogdyn::nalgebra::SVector<T, #n>),
    }
}

/// `#[doc = …]` attributes, one per line.
pub fn doc_lines(lines: &[String]) -> TokenStream {
    let lines = lines.iter().map(|l| format!(" {l}"));
    quote!(#(#[doc = #lines])*)
}

/// The doc line that states what a kernel executes.
pub fn cost_line(ops: &OpCount) -> String {
    format!(
        "Cost: {} additions, {} multiplications, {} divisions, {} trigonometric and {} square-root calls.",
        ops.add, ops.mul, ops.div, ops.trig, ops.sqrt
    )
}

/// `SMatrix<T, R, C>` built from row-major outputs.
pub fn matrix(rows: usize, cols: usize, outs: &[TokenStream]) -> TokenStream {
    let columns = (0..cols).map(|c| {
        let col = (0..rows).map(|r| &outs[r * cols + c]);
        quote!([#(#col),*])
    });
    quote!(::cogdyn::nalgebra::SMatrix::<T, #rows, #cols>::from_array_storage(
        ::cogdyn::nalgebra::ArrayStorage([#(#columns),*])
    ))
}

/// A column vector built from its outputs.
pub fn vector(outs: &[TokenStream]) -> TokenStream {
    matrix(outs.len(), 1, outs)
}

/// The generated struct and its constructors, the same for every mechanism: one public field
/// per runtime parameter (its declared name, documented with its default), the back end's
/// `extra` fields (a closed mechanism's options), `Default` with every parameter at its
/// default, and `new()` in `f64`. Every generated struct is `Copy + Send + Sync` (no hidden
/// state); `closed`: its `Default` needs `Real` (the loop options).
pub struct Shell<'a> {
    pub attrs: &'a TokenStream,
    pub doc: TokenStream,
    pub vis: &'a TokenStream,
    pub name: &'a Ident,
    pub params: &'a [Param],
    pub extra: Vec<(TokenStream, TokenStream)>,
    pub closed: bool,
}

/// The struct, `Default` and `new()` of a [`Shell`].
pub fn shell(s: Shell) -> TokenStream {
    let mut fields = Vec::new();
    let mut defaults = Vec::new();
    for p in s.params {
        let f = crate::frontend::naming::field_ident(&p.name);
        let docs = p.docs.iter().map(|d| d.as_str());
        let gap = (!p.docs.is_empty()).then(|| quote!(#[doc = ""]));
        let default = format!(" Default: `{:?}`.", p.default);
        let v = p.default;
        fields.push(quote!(#(#[doc = #docs])* #gap #[doc = #default] pub #f: T,));
        defaults.push(quote!(#f: T::lit(#v),));
    }
    let no_fields = s.params.is_empty() && s.extra.is_empty();
    for (f, d) in s.extra {
        fields.push(f);
        defaults.push(d);
    }
    if no_fields {
        fields.push(quote!(_scalar: ::core::marker::PhantomData<T>,));
        defaults.push(quote!(_scalar: ::core::marker::PhantomData,));
    }
    let (attrs, doc, vis, name) = (s.attrs, s.doc, s.vis, s.name);
    // A tree's struct works with SIMD lanes too; a closed one holds `Real` loop options.
    let default_bound = if s.closed {
        quote!(::cogdyn::Real)
    } else {
        quote!(::cogdyn::SimdReal)
    };
    quote! {
        #attrs
        #doc
        #[derive(Clone, Copy, Debug, PartialEq)]
        #vis struct #name<T = f64> {
            #(#fields)*
        }

        impl<T: #default_bound> ::core::default::Default for #name<T> {
            /// Every parameter at its declared default.
            fn default() -> Self {
                Self { #(#defaults)* }
            }
        }

        impl #name<f64> {
            /// The mechanism in `f64` with every parameter at its default.
            pub fn new() -> Self {
                Self::default()
            }
        }
    }
}

/// `OPERATION_COUNTS`: what every emitted kernel executes.
pub fn cost_table(costs: &[(String, OpCount)]) -> TokenStream {
    let n = costs.len();
    let entries = costs.iter().map(|(f, o)| {
        let (a, mu, d, t, s) = (o.add, o.mul, o.div, o.trig, o.sqrt);
        quote!(::cogdyn::OpCount { function: #f, add: #a, mul: #mu, div: #d, trig: #t, sqrt: #s })
    });
    quote! {
        /// Operation counts of every generated kernel (what the emitted code executes).
        pub const OPERATION_COUNTS: [::cogdyn::OpCount; #n] = [#(#entries),*];
    }
}

/// The outputs of a [`Shape::Symmetric`] kernel: the upper triangle row by row from sparse
/// `((row, col), node)` entries, structural zeros (absent entries) as `zero`.
pub fn upper_triangle(n: usize, entries: &[((usize, usize), NodeId)], zero: NodeId) -> Vec<NodeId> {
    (0..n)
        .flat_map(|r| (r..n).map(move |c| (r, c)))
        .map(|rc| {
            entries
                .iter()
                .find(|(at, _)| *at == rc)
                .map_or(zero, |&(_, e)| e)
        })
        .collect()
}

/// An unrolled solve of `H x = b` for a symmetric positive definite `H` whose structural
/// zeros are known at compile time, by the factorisation `H = Lᵀ D L` eliminated from the
/// last row up (Featherstone's `LTDL`): for a tree numbered parent-first, the zeros that
/// branches put in `H` stay zero in `L` (no fill-in), and every operation on them is skipped.
/// Any other pattern is handled too (its fill-in is tracked).
///
/// `nonzero` lists the upper-triangle entries `(r, c)`, `r ≤ c`, that may be non-zero; only
/// those entries of `h` are read. Returns the method and what it executes.
pub fn spd_solver(
    name: &Ident,
    n: usize,
    nonzero: &[(usize, usize)],
    vec_n: &TokenStream,
    max_statements: usize,
) -> (TokenStream, OpCount) {
    use quote::format_ident;
    let mut ops = OpCount::default();
    // Lower-triangle pattern: `(row, col)`, `row ≥ col`.
    let mut pattern: Pattern = nonzero.iter().map(|&(r, c)| (r.max(c), r.min(c))).collect();
    let mut body = ltdl_factor(n, &mut pattern, &mut ops);
    body.extend(quote!(::cogdyn::check_finite("tau", rhs)?;));
    body.extend(ltdl_substitute(n, &pattern, &mut ops));
    let xs: Vec<TokenStream> = (0..n)
        .map(|k| {
            let x = format_ident!("x{}", k + 1);
            quote!(#x)
        })
        .collect();
    let result = vector(&xs);
    let skipped = n * (n + 1) / 2 - pattern_upper_count(nonzero);
    let lets = body
        .clone()
        .into_iter()
        .filter(|t| matches!(t, proc_macro2::TokenTree::Ident(i) if i == "let"))
        .count();
    if lets > max_statements {
        return solver_call(name, n, nonzero, vec_n, lets, skipped, ops);
    }
    let structure = if skipped == 0 {
        "This mechanism's `H` has no structural zeros (a chain): the solve is dense.".to_string()
    } else {
        format!(
            "The {skipped} entries of the upper triangle that are structurally zero (joints on different branches) are never read; for a tree numbered parent-first `L` has no fill-in, so none is computed either (other patterns' fill-in is)."
        )
    };
    let doc = doc_lines(&[
        "Solves `H x = b` for the mass matrix's structure, unrolled: `H = Lᵀ D L` eliminated from"
            .into(),
        "the last row up (Featherstone's `LTDL`), then `Lᵀ y = b`, `x = L⁻¹ D⁻¹ y`.".into(),
        structure,
        String::new(),
        "# Errors".into(),
        "[`DynamicsError::NotPositiveDefinite`](::cogdyn::DynamicsError) with the row `k` whose"
            .into(),
        "pivot `d_k` is not positive and finite (rows are eliminated from the last one up);".into(),
        "[`DynamicsError::NonFinite`](::cogdyn::DynamicsError) naming `\"tau\"` for a non-finite `rhs`,".into(),
        "`\"qdd\"` for a non-finite solution (as [`cogdyn::solve_spd`](::cogdyn::solve_spd)).".into(),
        String::new(),
        cost_line(&ops),
    ]);
    let method = quote! {
        #doc
        #[inline]
        pub fn #name(&self, h: &::cogdyn::nalgebra::SMatrix<T, #n, #n>, rhs: &#vec_n)
            -> ::core::result::Result<#vec_n, ::cogdyn::DynamicsError>
        {
            #body
            let x = #result;
            ::cogdyn::check_finite("qdd", &x)?;
            ::core::result::Result::Ok(x)
        }
    };
    (method, ops)
}

/// The structurally non-zero entries `(row, col)`, `row ≥ col`, of a symmetric matrix.
type Pattern = std::collections::BTreeSet<(usize, usize)>;

/// `h`'s entries read into `a{i}_{j}` and factored in place, `H = Lᵀ D L` from the last row up:
/// pivots `d{k}` (checked), reciprocals `r{k}`, multipliers `l{k}_{i}`. `pattern` gains the
/// fill-in (none for a tree numbered parent-first).
fn ltdl_factor(n: usize, pattern: &mut Pattern, ops: &mut OpCount) -> TokenStream {
    use quote::format_ident;
    let a = |i: usize, j: usize| format_ident!("a{}_{}", i + 1, j + 1);
    let mut body = TokenStream::new();
    for &(i, j) in pattern.iter() {
        let x = a(i, j);
        body.extend(quote!(let #x = h[(#i, #j)];));
    }
    for k in 0..n {
        if pattern.insert((k, k)) {
            let x = a(k, k);
            body.extend(quote!(let #x = T::lit(0.0);));
        }
    }
    for k in (0..n).rev() {
        let (d, r, akk) = (
            format_ident!("d{}", k + 1),
            format_ident!("r{}", k + 1),
            a(k, k),
        );
        body.extend(quote! {
            let #d = #akk;
            // `!(d > 0)` also catches NaN.
            if !(#d > T::lit(0.0) && #d.is_finite()) {
                return ::core::result::Result::Err(
                    ::cogdyn::DynamicsError::NotPositiveDefinite { pivot: #k },
                );
            }
            let #r = T::lit(1.0) / #d;
        });
        ops.div += 1;
        let row: Vec<usize> = (0..k).filter(|&i| pattern.contains(&(k, i))).collect();
        for &i in row.iter().rev() {
            let (l, aki) = (format_ident!("l{}_{}", k + 1, i + 1), a(k, i));
            body.extend(quote!(let #l = #aki * #r;));
            ops.mul += 1;
            for &j in row.iter().filter(|&&j| j <= i) {
                let (aij, akj) = (a(i, j), a(k, j));
                if pattern.insert((i, j)) {
                    body.extend(quote!(let #aij = -(#l * #akj);));
                } else {
                    body.extend(quote!(let #aij = #aij - #l * #akj;));
                    ops.add += 1;
                }
                ops.mul += 1;
            }
        }
    }
    body
}

/// The private `__inverse_of_mass_matrix(h)` behind `mass_matrix_inverse` and
/// `forward_dynamics_derivatives`: `H⁻¹` from one `Lᵀ D L` factorisation over `H`'s structure
/// (the unrolled [`spd_solver`]'s), then one substitution per column of the identity,
/// symmetrised. Above the statement budget (the factorisation and one substitution counted
/// once), `N` calls of `solve` (which factorises each time). Either way a non-finite entry is
/// `NonFinite` naming `"mass_matrix_inverse"` (column-major index), checked after symmetrising.
pub fn spd_inverse(
    n: usize,
    nonzero: &[(usize, usize)],
    max_statements: usize,
    solve: &Ident,
) -> TokenStream {
    use quote::format_ident;
    let mut ops = OpCount::default();
    let mut pattern: Pattern = nonzero.iter().map(|&(r, c)| (r.max(c), r.min(c))).collect();
    let factor = ltdl_factor(n, &mut pattern, &mut ops);
    let substitute = ltdl_substitute(n, &pattern, &mut ops);
    let lets = factor
        .clone()
        .into_iter()
        .chain(substitute.clone())
        .filter(|t| matches!(t, proc_macro2::TokenTree::Ident(i) if i == "let"))
        .count();
    let mat = quote!(::cogdyn::nalgebra::SMatrix<T, #n, #n>);
    let vec_n = quote!(::cogdyn::nalgebra::SVector<T, #n>);
    let err = quote!(::cogdyn::DynamicsError);
    let name = format_ident!("__inverse_of_mass_matrix");
    let body = if lets <= max_statements {
        let xs: Vec<TokenStream> = (0..n)
            .map(|k| {
                let x = format_ident!("x{}", k + 1);
                quote!(#x)
            })
            .collect();
        let column = vector(&xs);
        quote! {
            #factor
            let mut inv = <#mat>::zeros();
            for k in 0..#n {
                let mut rhs = <#vec_n>::zeros();
                rhs[k] = T::lit(1.0);
                #substitute
                inv.set_column(k, &#column);
            }
        }
    } else {
        quote! {
            let mut inv = <#mat>::zeros();
            for k in 0..#n {
                let mut e = <#vec_n>::zeros();
                e[k] = T::lit(1.0);
                let x = self.#solve(h, &e).map_err(|e| match e {
                    #err::NonFinite { index, .. } => #err::NonFinite {
                        argument: "mass_matrix_inverse",
                        index: k * #n + index,
                    },
                    e => e,
                })?;
                inv.set_column(k, &x);
            }
        }
    };
    quote! {
        #[inline]
        fn #name(&self, h: &#mat) -> ::core::result::Result<#mat, #err> {
            #body
            // Rounding leaves the two triangles a few ulps apart; `H⁻¹` is symmetric.
            let inv = (inv + inv.transpose()) * T::lit(0.5);
            ::cogdyn::check_finite("mass_matrix_inverse", &inv)?;
            Ok(inv)
        }
    }
}

/// `Lᵀ y = rhs` from the last row up (`y{k}`), then `x = L⁻¹ D⁻¹ y` from the first row down
/// (`x{k}`), over the factor's pattern.
fn ltdl_substitute(n: usize, pattern: &Pattern, ops: &mut OpCount) -> TokenStream {
    use quote::format_ident;
    let id = |v: &str, k: usize| format_ident!("{v}{}", k + 1);
    let l = |i: usize, j: usize| format_ident!("l{}_{}", i + 1, j + 1);
    // `start − Σ l_ij v_j` over the given (multiplier, value) pairs.
    let mut sweep = |start: TokenStream, terms: Vec<(Ident, Ident)>| {
        terms.into_iter().fold(start, |e, (l, v)| {
            ops.add += 1;
            ops.mul += 1;
            quote!(#e - #l * #v)
        })
    };
    let mut body = TokenStream::new();
    for k in (0..n).rev() {
        let terms = ((k + 1)..n)
            .filter(|&i| pattern.contains(&(i, k)))
            .map(|i| (l(i, k), id("y", i)))
            .collect();
        let (y, e) = (id("y", k), sweep(quote!(rhs[#k]), terms));
        body.extend(quote!(let #y = #e;));
    }
    for k in 0..n {
        let terms = (0..k)
            .filter(|&j| pattern.contains(&(k, j)))
            .map(|j| (l(k, j), id("x", j)))
            .collect();
        let (x, y, r) = (id("x", k), id("y", k), id("r", k));
        let e = sweep(quote!(#y * #r), terms);
        body.extend(quote!(let #x = #e;));
    }
    ops.mul += n;
    body
}

/// Upper-triangle entries of a pattern, each once.
fn pattern_upper_count(nonzero: &[(usize, usize)]) -> usize {
    let set: std::collections::BTreeSet<(usize, usize)> =
        nonzero.iter().map(|&(r, c)| (r.min(c), r.max(c))).collect();
    set.len()
}

/// The parents of a tree pattern: `λ(j)` = the largest `i < j` with `H_ij ≠ 0`, when the
/// entries `H_ij ≠ 0` (`i < j`) are exactly the ancestors of `j` under `λ`; else `None`.
fn tree_parents(n: usize, nonzero: &[(usize, usize)]) -> Option<Vec<Option<usize>>> {
    let set: std::collections::BTreeSet<(usize, usize)> = nonzero
        .iter()
        .filter(|(r, c)| r != c)
        .map(|&(r, c)| (r.min(c), r.max(c)))
        .collect();
    let parent: Vec<Option<usize>> = (0..n)
        .map(|j| (0..j).rev().find(|&i| set.contains(&(i, j))))
        .collect();
    for j in 0..n {
        let mut ancestors = std::collections::BTreeSet::new();
        let mut i = parent[j];
        while let Some(a) = i {
            ancestors.insert(a);
            i = parent[a];
        }
        let row: std::collections::BTreeSet<usize> =
            (0..j).filter(|&i| set.contains(&(i, j))).collect();
        if row != ancestors {
            return None;
        }
    }
    Some(parent)
}

/// The solve of [`spd_solver`] when unrolling it would exceed the statement budget (`lets`):
/// a call of the runtime's loop over the same tree ([`cogdyn::solve_spd_tree`], the same
/// arithmetic) or, for a pattern that is not a tree's, its dense `L D Lᵀ`.
fn solver_call(
    name: &Ident,
    n: usize,
    nonzero: &[(usize, usize)],
    vec_n: &TokenStream,
    lets: usize,
    skipped: usize,
    ops: OpCount,
) -> (TokenStream, OpCount) {
    let (call, how) = match tree_parents(n, nonzero) {
        Some(parent) => {
            // A root is marked by its own index (any entry not below it is a root): a literal that
            // fits every target's `usize`, unlike the host's `usize::MAX`.
            let p = parent.iter().enumerate().map(|(k, p)| p.unwrap_or(k));
            (
                quote!(::cogdyn::solve_spd_tree(h, rhs, &[#(#p),*])),
                format!("the runtime's loop over this mechanism's tree ([`cogdyn::solve_spd_tree`](::cogdyn::solve_spd_tree), `H = Lᵀ D L` from the last row up, the same algorithm as unrolled, rounding aside): the {skipped} structural zeros of the upper triangle are never read or computed."),
            )
        }
        None => (
            quote!(::cogdyn::solve_spd(h, rhs)),
            "the runtime's dense `L D Lᵀ` ([`cogdyn::solve_spd`](::cogdyn::solve_spd)); the cost below is the structured count, which the dense loop exceeds.".to_string(),
        ),
    };
    let doc = doc_lines(&[
        "Solves `H x = b` for the mass matrix's structure.".into(),
        format!(
            "Unrolled it would take {lets} statements, above the budget (`#[cogdyn(max_statements)]`), so it is"
        ),
        how,
        String::new(),
        "# Errors".into(),
        "As [`cogdyn::solve_spd`](::cogdyn::solve_spd).".into(),
        String::new(),
        cost_line(&ops),
    ]);
    let method = quote! {
        #doc
        #[inline]
        pub fn #name(&self, h: &::cogdyn::nalgebra::SMatrix<T, #n, #n>, rhs: &#vec_n)
            -> ::core::result::Result<#vec_n, ::cogdyn::DynamicsError>
        {
            #call
        }
    };
    (method, ops)
}

/// Forward dynamics from one kinematics pass: the kernel `mass_matrix_and_bias` (`H` and `B`
/// in one body, sharing every sine, rotation and velocity), [`spd_solver`] for `H`'s structure
/// (`solve_mass_matrix`) and `forward_dynamics` combining them. Returns the kernel (any
/// `SimdReal` scalar) and the two methods that compare and branch (`Real` only).
///
/// `upper`: `H`'s upper triangle row by row ([`upper_triangle`]), `nonzero` its entries that are
/// not structurally zero, `bias`: `B` per coordinate.
pub fn forward_dynamics(
    b: &mut impl Backend,
    n: usize,
    upper: Vec<NodeId>,
    nonzero: &[(usize, usize)],
    bias: Vec<NodeId>,
    max_statements: usize,
) -> (TokenStream, TokenStream) {
    let mut outputs = upper;
    outputs.extend(bias);
    let kernel = Kernel::new(
        "mass_matrix_and_bias",
        Args::QQd,
        outputs,
        Shape::SymmetricAndCoordinates(n),
        vec![
            "`(H(θ), B(θ, θ̇))` in one pass: the same numbers as `mass_matrix` and `bias`, with"
                .into(),
            "their shared kinematics (sines, rotations, velocities) computed once.".into(),
        ],
    );
    let one_pass = method(b, kernel);
    let mut out = TokenStream::new();
    let solve = b.fn_ident("solve_mass_matrix");
    let vec_n = b.coordinates_type();
    let vec_q = b.configuration_type();
    let (solver, ops) = spd_solver(&solve, n, nonzero, &vec_n, max_statements);
    b.record_cost(solve.to_string(), ops);
    out.extend(solver);
    let (f, hb) = (
        b.fn_ident("forward_dynamics"),
        b.fn_ident("mass_matrix_and_bias"),
    );
    out.extend(quote! {
        /// Forward dynamics `θ̈ = H⁻¹(τ − B)` (eq. 20): `H` and `B` from one pass
        /// (`mass_matrix_and_bias`), then the `Lᵀ D L` solve of `solve_mass_matrix` (unrolled over
        /// the tree's structure, or the runtime's loop above the statement budget; no inverse).
        ///
        /// # Errors
        /// [`DynamicsError::NotPositiveDefinite`](::cogdyn::DynamicsError) when `H` is not
        /// positive definite (e.g. a non-physical parameter set at run time, or a non-finite
        /// `q`); [`DynamicsError::NonFinite`](::cogdyn::DynamicsError) naming `"tau"` when
        /// `τ − B` is not finite (a non-finite `qd` or `tau`; `forward_dynamics_checked` names
        /// the argument), `"qdd"` when the result overflows: never `Ok` with a non-finite entry.
        #[inline]
        pub fn #f(&self, q: &#vec_q, qd: &#vec_n, tau: &#vec_n)
            -> ::core::result::Result<#vec_n, ::cogdyn::DynamicsError>
        {
            let (h, b) = self.#hb(q, qd);
            self.#solve(&h, &(tau - b))
        }
    });
    (one_pass, out)
}

/// `(r, c)` of the entries of a row-by-row upper triangle that are not the constant zero.
pub fn nonzero_upper(g: &crate::sym::Graph, n: usize, upper: &[NodeId]) -> Vec<(usize, usize)> {
    let at = (0..n).flat_map(|r| (r..n).map(move |c| (r, c)));
    at.zip(upper)
        .filter(|&(_, &e)| !g.is_zero(e))
        .map(|(rc, _)| rc)
        .collect()
}

/// The outputs of the kernel `name` of a table.
pub fn outputs_of(kernels: &[Kernel], name: &str) -> Vec<NodeId> {
    kernels
        .iter()
        .find(|k| k.name == name)
        .map(|k| k.outputs.clone())
        .unwrap_or_default()
}
