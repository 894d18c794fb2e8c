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
    /// A symmetric `n × n` matrix from its upper triangle, row by row (`(0,0), (0,1), …,
    /// (1,1), …`): each entry is computed once, and an off-diagonal one bound to a local
    /// `h{r}{c}` (1-based) that both of its places read, so the code executes what is counted.
    Symmetric(usize),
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

    /// The type of the coordinate vectors, `SVector<T, N>`.
    fn coordinates_type(&self) -> TokenStream;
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
    let args = match k.args {
        Args::Q => quote!(q: &#vec_n),
        Args::QQd => quote!(q: &#vec_n, qd: &#vec_n),
        Args::QQdQdd => quote!(q: &#vec_n, qd: &#vec_n, qdd: &#vec_n),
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
        Shape::Symmetric(n) => {
            let mut full = vec![quote!(T::lit(0.0)); n * n];
            let mut it = outs.iter();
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
            (
                quote!(::cogdyn::nalgebra::SMatrix<T, #n, #n>),
                matrix(n, n, &full),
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
        pub fn #f(&self, #args) -> #ret { #body #result }
    }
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
/// default, and `new()` in `f64`. `closed`: the struct holds a `Cell` (the loop-closure warm
/// start), so it is not `Copy`.
pub struct Shell<'a> {
    pub attrs: &'a TokenStream,
    pub doc: TokenStream,
    pub vis: &'a TokenStream,
    pub name: &'a Ident,
    pub params: &'a [Param],
    pub extra: Option<(TokenStream, TokenStream)>,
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
    if let Some((f, d)) = s.extra {
        fields.push(f);
        defaults.push(d);
    } else if s.params.is_empty() {
        fields.push(quote!(_scalar: ::core::marker::PhantomData<T>,));
        defaults.push(quote!(_scalar: ::core::marker::PhantomData,));
    }
    let (derives, bound) = if s.closed {
        // A `Cell` is not `Copy`.
        (
            quote!(#[derive(Clone, Debug, PartialEq)]),
            quote!(: ::core::marker::Copy),
        )
    } else {
        (quote!(#[derive(Clone, Copy, Debug, PartialEq)]), quote!())
    };
    let (attrs, doc, vis, name) = (s.attrs, s.doc, s.vis, s.name);
    quote! {
        #attrs
        #doc
        #derives
        #vis struct #name<T #bound = f64> {
            #(#fields)*
        }

        impl<T: ::cogdyn::Real> ::core::default::Default for #name<T> {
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
