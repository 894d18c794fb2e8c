//! Validation: from the syntax tree to a [`Mechanism`], every problem reported at its token.
//!
//! Four passes:
//! 1. declarations: the tables of parameters, links, joints and loop-closing joints (the first of
//!    a name wins; joints and loops share one namespace) and the parameter defaults, so items may
//!    come in any order;
//! 2. items in source order: fields, values and names, so errors come out roughly in the order
//!    the user reads them;
//! 3. the joint tree: one parent joint per link, no cycles, every link hanging from `ground`;
//!    then every loop must span at least two tree joints;
//! 4. mobility: the closure mode, the degrees of freedom and the independent coordinates
//!    (see [`check_mobility`]).
//!
//! Each check is careful not to cascade: a value that already failed is not checked again, a
//! joint with an unresolved parent ends the walk up the tree silently, a link whose would-be
//! parent joint has an error is not also reported as "not connected", and the mobility count is
//! skipped when a malformed or duplicate joint makes the counts unreliable.

use std::collections::HashMap;

use proc_macro2::Span;
use quote::{ToTokens, quote};
use syn::{Expr, Ident, Lit};

use crate::ast::{self, EntryValue, Item};
use crate::frontend::Ctxt;
use crate::frontend::suggest::closest;
use crate::frontend::values::{Converter, VALUE_HELP, ungroup};
use crate::model::{self, Closure, JointKind, Mechanism, Scalar, Vec2};

/// The fixed base: a valid parent, never a child, never a link name.
const GROUND: &str = "ground";
/// The only named constant in values.
const PI: &str = "PI";

const REVOLUTE: &str = "revolute";
const PRISMATIC: &str = "prismatic";

const MASS: &str = "mass";
const INERTIA: &str = "inertia";
const COG: &str = "cog";
const POINTS: &str = "points";

const PARENT: &str = "parent";
const CHILD: &str = "child";
const AT: &str = "at";
const ANGLE: &str = "angle";
const AXIS: &str = "axis";
const ACTIVE: &str = "active";
const INDEPENDENT: &str = "independent";
const FOLLOWS: &str = "follows";
const CHILD_AT: &str = "child_at";

/// The functions of values: name, model function, parameter list (for messages).
/// What a field's entry must look like.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Shape {
    /// `key: value`
    Value,
    /// bare `key`
    Flag,
    /// `key { ... }`
    Block,
}

struct FieldSpec {
    name: &'static str,
    shape: Shape,
    required: bool,
    /// Listed among the expected fields of an unknown-field error. An unlisted field is
    /// recognised only to be rejected with a specific message (`active` on a loop).
    listed: bool,
}

const fn field(name: &'static str, shape: Shape, required: bool) -> FieldSpec {
    FieldSpec {
        name,
        shape,
        required,
        listed: true,
    }
}

const fn unlisted(name: &'static str, shape: Shape) -> FieldSpec {
    FieldSpec {
        name,
        shape,
        required: false,
        listed: false,
    }
}

const LINK_FIELDS: &[FieldSpec] = &[
    field(MASS, Shape::Value, true),
    field(INERTIA, Shape::Value, true),
    field(COG, Shape::Value, true),
    field(POINTS, Shape::Block, false),
];

const JOINT_FIELDS: &[FieldSpec] = &[
    field(PARENT, Shape::Value, true),
    field(CHILD, Shape::Value, true),
    field(AT, Shape::Value, false),
    field(ANGLE, Shape::Value, false),
    field(AXIS, Shape::Value, false),
    field(ACTIVE, Shape::Flag, false),
    field(INDEPENDENT, Shape::Flag, false),
    field(FOLLOWS, Shape::Value, false),
];

/// A loop-closing joint: a tree joint's geometry plus the point on the child. It is never a
/// coordinate, so `active`, `independent` and `follows` are recognised only to explain why they
/// do not apply.
const LOOP_FIELDS: &[FieldSpec] = &[
    field(PARENT, Shape::Value, true),
    field(CHILD, Shape::Value, true),
    field(AT, Shape::Value, false),
    field(CHILD_AT, Shape::Value, false),
    field(ANGLE, Shape::Value, false),
    field(AXIS, Shape::Value, false),
    unlisted(ACTIVE, Shape::Flag),
    unlisted(INDEPENDENT, Shape::Flag),
    unlisted(FOLLOWS, Shape::Value),
];

/// Checks a parsed definition; on failure the error holds every problem found.
pub fn check(def: &ast::Definition) -> syn::Result<Mechanism> {
    let cx = Ctxt::new();
    let mech = check_in(&cx, def);
    cx.check()?;
    mech.ok_or_else(|| {
        syn::Error::new(
            def.name.span(),
            "internal error in cog_mechanism: the definition was rejected without a message",
        )
    })
}

fn check_in(cx: &Ctxt, def: &ast::Definition) -> Option<Mechanism> {
    let options = crate::frontend::options::header_options(cx, &def.attrs);
    let (max_statements, derivatives) = (options.max_statements, options.derivatives);
    if let Some(span) = options.runtime_inertia {
        cx.error_at(
            span,
            "`inertial_parameters = runtime` is an option of the spatial language and of URDF models; in the planar language declare the masses, COGs and inertias to change at run time as `param`s",
        );
    }
    let decls = Decls::collect(def);
    let params = ParamTable::evaluate(&decls);
    let values = Values {
        cx,
        scope: Scope::Runtime,
        decls: &decls,
        table: &params,
    };

    // Pass 2: the items in source order.
    let mut gravity_item: Option<&ast::Gravity> = None;
    let mut gravity = None;
    let mut links: Vec<Option<model::Link>> = vec![None; decls.links.len()];
    let mut joints: Vec<Option<JointOut>> = (0..decls.joints.len()).map(|_| None).collect();
    let mut loops: Vec<Option<LoopOut>> = (0..decls.loops.len()).map(|_| None).collect();
    // Links that must not be reported as "not connected": their parent joint has an error.
    let mut excused = vec![false; decls.links.len()];
    let mut any_joint = false;
    for item in &def.items {
        match item {
            Item::Error(err) => cx.syn_error(err.error.clone()),
            Item::Param(p) => {
                if let Some(i) = decls.param(p) {
                    params.report(cx, i);
                    continue;
                }
                doc_strings(cx, &p.attrs, "a parameter");
                let msg = if p.name == PI {
                    "`PI` is the constant π and cannot name a parameter".to_owned()
                } else {
                    format!(
                        "duplicate parameter `{}`: `param {0}` is already declared above",
                        p.name
                    )
                };
                cx.error_spanned_by(&p.name, msg);
                let consts = values.with_scope(Scope::Const);
                consts.scalar(&p.value, p.eq_token.span, "the default");
            }
            Item::Gravity(g) => {
                doc_strings(cx, &g.attrs, "`gravity`");
                let first = gravity_item.is_none();
                if !first {
                    cx.error_spanned_by(
                        g.gravity_token,
                        "duplicate `gravity`: it is already given above",
                    );
                }
                let vector = values.vector(&g.value, g.colon_token.span, "`gravity`");
                if first {
                    gravity_item = Some(g);
                    gravity = vector;
                }
            }
            Item::Link(l) => {
                // Doc comments on links are accepted but not forwarded (the model has none).
                doc_strings(cx, &l.attrs, "a link");
                let index = decls.link(l);
                if l.name == GROUND {
                    cx.error_spanned_by(
                        &l.name,
                        "`ground` is the fixed base and cannot name a link; choose another name",
                    );
                } else if index.is_none() {
                    cx.error_spanned_by(
                        &l.name,
                        format!(
                            "duplicate link `{}`: `link {0}` is already declared above",
                            l.name
                        ),
                    );
                }
                let checked = check_link(&values, l);
                if let Some(i) = index {
                    links[i] = checked;
                }
            }
            Item::Joint(j) => {
                any_joint = true;
                doc_strings(cx, &j.attrs, "a joint");
                let index = decls.joint(j);
                if index.is_none() {
                    decls.report_duplicate(cx, j, "joint");
                }
                let checked = check_joint(&values, &decls, j, index, &mut excused);
                match index {
                    Some(i) => joints[i] = Some(checked),
                    // Its child would otherwise look unconnected.
                    None => {
                        if let Some((child, _)) = checked.child {
                            excused[child] = true;
                        }
                    }
                }
            }
            Item::Loop(l) => {
                doc_strings(cx, &l.attrs, "a loop joint");
                let index = decls.loop_joint(l);
                if index.is_none() {
                    decls.report_duplicate(cx, l, "loop");
                }
                let checked = check_loop(&values, &decls, l, &mut excused);
                if let Some(i) = index {
                    loops[i] = Some(checked);
                }
            }
        }
    }
    if !any_joint && !decls.recovered.joint {
        cx.error_spanned_by(
            &def.name,
            format!(
                "mechanism `{}` has no joints; add at least one `joint`",
                def.name
            ),
        );
    }

    // Pass 3: the tree, then the loops across it.
    let tree = check_tree(cx, &decls, &joints, &loops, &excused, any_joint);
    if let Some((_, parent_joint)) = &tree {
        check_loop_spans(cx, &joints, &loops, parent_joint);
    }
    // The mechanism as resolved so far (every item valid, mobility not yet decided): the rank
    // of run-time loops where they close needs its kinematics.
    let resolved = (cx.error_count() == 0)
        .then(|| {
            Resolved {
                def,
                max_statements,
                derivatives,
                params: &params.params,
                gravity: gravity.clone(),
                links: &links,
                joints: &joints,
                loops: &loops,
                tree: tree.clone(),
            }
            .mechanism()
        })
        .flatten();
    let rank = resolved.as_ref().and_then(run_time_loop_rank);
    let redundant = rank.as_ref().map_or(Vec::new(), |r| r.dropped.clone());
    // Pass 4: mobility. It needs only the declarations, so it runs even after other errors.
    let mobility = check_mobility(cx, &decls, redundant.len());
    check_generated_names(cx, &decls);
    if cx.error_count() > 0 {
        return None;
    }
    let (closure, dof, independent) = mobility?;
    Some(Mechanism {
        closure,
        dof,
        independent,
        redundant_rows: redundant,
        loop_rank: rank,
        ..resolved?
    })
}

/// What the passes resolved, before mobility is decided.
struct Resolved<'a> {
    def: &'a ast::Definition,
    max_statements: usize,
    derivatives: bool,
    params: &'a [model::Param],
    gravity: Option<Vec2>,
    links: &'a [Option<model::Link>],
    joints: &'a [Option<JointOut>],
    loops: &'a [Option<LoopOut>],
    tree: Option<(Vec<usize>, Vec<usize>)>,
}

impl Resolved<'_> {
    /// The mechanism, as a tree (`closure`, `dof` and `independent` not decided yet), if every
    /// item resolved.
    fn mechanism(self) -> Option<Mechanism> {
        let (topo, parent_joint) = self.tree?;
        Some(Mechanism {
            attrs: crate::frontend::options::forwarded(&self.def.attrs),
            max_statements: self.max_statements,
            derivatives: self.derivatives,
            vis: self.def.vis.to_token_stream(),
            name: crate::frontend::naming::name(&self.def.name),
            name_span: self.def.name.span(),
            params: self.params.to_vec(),
            gravity: self.gravity.unwrap_or_else(zero2),
            links: self.links.iter().cloned().collect::<Option<_>>()?,
            joints: (self.joints.iter())
                .map(|j| j.as_ref().and_then(|j| j.model.clone()))
                .collect::<Option<_>>()?,
            topo,
            parent_joint,
            loops: (self.loops.iter())
                .map(|l| l.as_ref().and_then(|l| l.model.clone()))
                .collect::<Option<_>>()?,
            closure: Closure::Tree,
            dof: 0,
            independent: Vec::new(),
            redundant_rows: Vec::new(),
            loop_rank: None,
        })
    }
}

/// The rank of loops closed at run time where they close ([`crate::rank`]), for a mechanism
/// with loops and no `follows`.
fn run_time_loop_rank(m: &Mechanism) -> Option<crate::rank::Rank> {
    let implicit = !m.loops.is_empty() && m.joints.iter().all(|j| j.follows.is_none());
    implicit.then(|| {
        crate::codegen::loop_rank(&Mechanism {
            closure: Closure::Implicit,
            ..m.clone()
        })
    })
}

/// The generated items named after links and points must not collide (links `link1` and
/// `dot_link1` would both give `cog_jacobian_dot_link1`), and parameters must not take a field
/// the generated struct defines itself.
fn check_generated_names(cx: &Ctxt, decls: &Decls) {
    use crate::frontend::naming::{Kind, RESERVED_FIELDS, collisions};
    let mut names: Vec<(Kind, String, &Ident)> = Vec::new();
    for link in &decls.links {
        names.push((
            Kind::PlanarLink,
            crate::frontend::naming::name(&link.name),
            &link.name,
        ));
        for entry in &link.body.entries {
            if entry.key == POINTS
                && let EntryValue::Block(points) = &entry.value
            {
                for p in &points.entries {
                    names.push((
                        Kind::PlanarPoint,
                        crate::frontend::naming::name(&p.key),
                        &p.key,
                    ));
                }
            }
        }
    }
    let keyed: Vec<(Kind, &str)> = names.iter().map(|(k, n, _)| (*k, n.as_str())).collect();
    for (i, item, first) in collisions(&keyed) {
        let (kind, name, ident) = &names[i];
        let what = if *kind == Kind::PlanarLink {
            "link"
        } else {
            "point"
        };
        cx.error_spanned_by(
            ident,
            format!(
                "{what} `{name}` generates the method `{item}`, which {first} already generates; rename one of them"
            ),
        );
    }
    for p in &decls.params {
        let name = crate::frontend::naming::name(&p.name);
        if RESERVED_FIELDS.contains(&name.as_str()) {
            cx.error_spanned_by(
                &p.name,
                format!(
                    "`{name}` is a field of every generated struct and cannot name a parameter"
                ),
            );
        }
    }
}

/// Pass 1: the declared names. The first declaration of a name is the one referred to.
struct Decls<'a> {
    params: Vec<&'a ast::Param>,
    param_index: HashMap<String, usize>,
    links: Vec<&'a ast::Link>,
    link_index: HashMap<String, usize>,
    joints: Vec<&'a ast::Joint>,
    joint_index: HashMap<String, usize>,
    /// For each joint, whether it has a `follows` field (as written; the formula may be broken).
    /// Decides which coordinates a `follows` formula may use, whatever the order of the joints.
    follows: Vec<bool>,
    /// Loop-closing joints. They share the joint namespace: a name is in at most one index.
    loops: Vec<&'a ast::Joint>,
    loop_index: HashMap<String, usize>,
    /// A joint or loop name declared twice (reported in pass 2): the counts of pass 4 would be
    /// off by the duplicate.
    duplicate_joint: bool,
    recovered: Recovered,
}

/// What the malformed items (already reported) might have declared: references to those names
/// and checks that need every joint are not reported, as they would only repeat the error.
#[derive(Default)]
struct Recovered {
    /// Names of malformed items that may be links, parameters or joints.
    names: Vec<String>,
    /// A malformed item of unknown name: any name may be declared.
    unnamed: bool,
    /// A malformed item may be a joint: any link may have a parent, there may be joints.
    joint: bool,
    /// A malformed item may be a loop-closing joint: the loops are not all known.
    loops: bool,
}

impl Recovered {
    fn note(&mut self, err: &ast::ItemError) {
        let keyword = err.keyword.as_ref().map(Ident::to_string);
        let name = err.name.as_ref().map(Ident::to_string);
        match (keyword.as_deref(), name) {
            (Some("gravity"), _) => {}
            (Some("param" | "link"), Some(name)) => self.names.push(name),
            // A joint name may be used in a `follows` formula.
            (Some("joint"), name) => {
                self.names.extend(name);
                self.joint = true;
            }
            (Some("loop"), name) => {
                self.names.extend(name);
                self.loops = true;
            }
            (Some(_), Some(name)) => {
                self.names.push(name);
                self.joint = true;
                self.loops = true;
            }
            _ => {
                self.unnamed = true;
                self.joint = true;
                self.loops = true;
            }
        }
    }

    fn may_declare(&self, name: &Ident) -> bool {
        self.unnamed || self.names.iter().any(|n| name == n)
    }
}

impl<'a> Decls<'a> {
    fn collect(def: &'a ast::Definition) -> Self {
        let mut decls = Decls {
            params: Vec::new(),
            param_index: HashMap::new(),
            links: Vec::new(),
            link_index: HashMap::new(),
            joints: Vec::new(),
            joint_index: HashMap::new(),
            follows: Vec::new(),
            loops: Vec::new(),
            loop_index: HashMap::new(),
            duplicate_joint: false,
            recovered: Recovered::default(),
        };
        for item in &def.items {
            match item {
                Item::Param(p) if p.name != PI => {
                    register(&mut decls.params, &mut decls.param_index, &p.name, p);
                }
                Item::Link(l) if l.name != GROUND => {
                    register(&mut decls.links, &mut decls.link_index, &l.name, l);
                }
                Item::Joint(j) | Item::Loop(j) => {
                    if decls.joint_decl(&j.name).is_some() {
                        decls.duplicate_joint = true;
                    } else if matches!(item, Item::Joint(_)) {
                        register(&mut decls.joints, &mut decls.joint_index, &j.name, j);
                        decls.follows.push(has_field(&j.body, FOLLOWS));
                    } else {
                        register(&mut decls.loops, &mut decls.loop_index, &j.name, j);
                    }
                }
                Item::Error(err) => decls.recovered.note(err),
                _ => {}
            }
        }
        decls
    }

    /// The index of `p` if it is the registered declaration of its name.
    fn param(&self, p: &ast::Param) -> Option<usize> {
        let i = *self
            .param_index
            .get(&crate::frontend::naming::name(&p.name))?;
        std::ptr::eq(self.params[i], p).then_some(i)
    }

    fn link(&self, l: &ast::Link) -> Option<usize> {
        let i = *self
            .link_index
            .get(&crate::frontend::naming::name(&l.name))?;
        std::ptr::eq(self.links[i], l).then_some(i)
    }

    fn joint(&self, j: &ast::Joint) -> Option<usize> {
        let i = *self
            .joint_index
            .get(&crate::frontend::naming::name(&j.name))?;
        std::ptr::eq(self.joints[i], j).then_some(i)
    }

    fn loop_joint(&self, l: &ast::Joint) -> Option<usize> {
        let i = *self
            .loop_index
            .get(&crate::frontend::naming::name(&l.name))?;
        std::ptr::eq(self.loops[i], l).then_some(i)
    }

    /// The keyword of the registered joint or loop of this name.
    fn joint_decl(&self, name: &Ident) -> Option<&'static str> {
        let name = crate::frontend::naming::name(name);
        if self.joint_index.contains_key(&name) {
            Some("joint")
        } else if self.loop_index.contains_key(&name) {
            Some("loop")
        } else {
            None
        }
    }

    /// Reports a joint or loop (`keyword`) whose name is already taken.
    fn report_duplicate(&self, cx: &Ctxt, j: &ast::Joint, keyword: &str) {
        let first = self.joint_decl(&j.name).unwrap_or(keyword);
        let shared = if first == keyword {
            ""
        } else {
            " (joints and loop joints share one namespace)"
        };
        cx.error_spanned_by(
            &j.name,
            format!(
                "duplicate {keyword} `{}`: `{first} {0}` is already declared above{shared}",
                j.name
            ),
        );
    }

    /// Link names in declaration order.
    fn link_names(&self) -> impl Iterator<Item = String> + '_ {
        self.links
            .iter()
            .map(|l| crate::frontend::naming::name(&l.name))
    }
}

/// Whether a body has an entry `key`, whatever its shape.
fn has_field(body: &ast::Body, key: &str) -> bool {
    body.entries.iter().any(|e| e.key == key)
}

fn register<'a, T>(
    list: &mut Vec<&'a T>,
    index: &mut HashMap<String, usize>,
    name: &Ident,
    item: &'a T,
) {
    index
        .entry(crate::frontend::naming::name(name))
        .or_insert_with(|| {
            list.push(item);
            list.len() - 1
        });
}

/// The parameters with their defaults, evaluated before the items that use them.
struct ParamTable {
    params: Vec<model::Param>,
    /// Whether each default evaluated; a broken one silences value checks that use it.
    ok: Vec<bool>,
    /// The problems found in each default, reported in pass 2 at the parameter's place.
    errors: Vec<Option<syn::Error>>,
}

impl ParamTable {
    fn evaluate(decls: &Decls) -> Self {
        let mut table = ParamTable {
            params: Vec::new(),
            ok: Vec::new(),
            errors: Vec::new(),
        };
        for p in &decls.params {
            // A separate context, so these errors can be reported in source order later.
            let cx = Ctxt::new();
            let docs = doc_strings(&cx, &p.attrs, "a parameter");
            let values = Values {
                cx: &cx,
                scope: Scope::Const,
                decls,
                table: &table,
            };
            let default = values
                .scalar(&p.value, p.eq_token.span, "the default")
                .and_then(|s| values.eval(&s));
            table.params.push(model::Param {
                name: crate::frontend::naming::name(&p.name),
                default: default.unwrap_or(f64::NAN),
                docs,
            });
            table.ok.push(default.is_some());
            table.errors.push(cx.check().err());
        }
        table
    }

    fn report(&self, cx: &Ctxt, i: usize) {
        if let Some(err) = &self.errors[i] {
            cx.syn_error(err.clone());
        }
    }
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Scope {
    /// A parameter default: numbers, `PI`, arithmetic and functions only.
    Const,
    /// Any other value: parameters too.
    Runtime,
    /// The `follows` formula of a joint (its index; `None` for a duplicate): joint coordinates
    /// too, of the joints without `follows` other than this one.
    Follows(Option<usize>),
}

/// Interprets value tokens as [`Scalar`]s and vectors, against the declared parameters.
#[derive(Clone, Copy)]
struct Values<'a> {
    cx: &'a Ctxt,
    scope: Scope,
    decls: &'a Decls<'a>,
    table: &'a ParamTable,
}

impl Values<'_> {
    /// Converts an expression, reporting every unsupported part of it; names are this
    /// language's (parameters, and joint coordinates in `follows`).
    fn scalar_expr(&self, expr: &Expr) -> Option<Scalar> {
        let names = |path: &syn::ExprPath| self.name(path);
        Converter {
            cx: self.cx,
            names: &names,
        }
        .scalar(expr)
    }

    fn with_scope(self, scope: Scope) -> Self {
        Values { scope, ..self }
    }

    /// Parses the tokens of one value; `before` is the `:` or `=` (where a missing value is
    /// reported) and `what` names the value in that message.
    fn expr(&self, value: &ast::Value, before: Span, what: &str) -> Option<Expr> {
        if value.is_empty() {
            self.cx
                .error_at(before, format!("missing value for {what}"));
            return None;
        }
        let parser = |input: syn::parse::ParseStream| {
            let expr: Expr = input.parse()?;
            if !input.is_empty() {
                // `2 m`: most likely a forgotten `*`. (A forgotten `,` before the next field
                // ends the value already, see `ast`.)
                return Err(input.error("expected an operator (`+ - * /`) or the end of the value"));
            }
            Ok(expr)
        };
        match syn::parse::Parser::parse2(parser, value.tokens.clone()) {
            Ok(expr) => Some(expr),
            Err(err) => {
                self.cx.syn_error(err);
                None
            }
        }
    }

    /// A finite scalar value.
    fn scalar(&self, value: &ast::Value, before: Span, what: &str) -> Option<Scalar> {
        let expr = self.expr(value, before, what)?;
        self.finite_scalar(&expr)
    }

    /// A scalar that must be positive with the parameter defaults (masses, inertias).
    fn positive(&self, value: &ast::Value, before: Span, what: &str) -> Option<Scalar> {
        let expr = self.expr(value, before, &format!("`{what}`"))?;
        let scalar = self.finite_scalar(&expr)?;
        if let Some(x) = self.eval(&scalar)
            && x <= 0.0
        {
            let with = self.with_defaults(&scalar);
            self.cx
                .error_spanned_by(&expr, format!("{what} must be positive, found {x}{with}"));
            return None;
        }
        Some(scalar)
    }

    /// A planar vector `[x, y]` of finite scalars.
    fn vector(&self, value: &ast::Value, before: Span, what: &str) -> Option<Vec2> {
        let expr = self.expr(value, before, what)?;
        self.vector_expr(&expr)
    }

    fn vector_expr(&self, expr: &Expr) -> Option<Vec2> {
        let Expr::Array(array) = ungroup(expr) else {
            self.cx
                .error_spanned_by(expr, "expected a planar vector [x, y]");
            return None;
        };
        let n = array.elems.len();
        if n != 2 {
            let msg = format!("expected a planar vector [x, y] (2 elements), found {n}");
            if n > 2 {
                // Point at what should go.
                let extra = array.elems.iter().skip(2);
                self.cx.error_spanned_by(quote!(#(#extra)*), msg);
            } else {
                self.cx.error_at(array.bracket_token.span.join(), msg);
            }
            return None;
        }
        let x = self.finite_scalar(&array.elems[0]);
        let y = self.finite_scalar(&array.elems[1]);
        Some([x?, y?])
    }

    /// A scalar that evaluates to a finite number (if it can be evaluated at all).
    fn finite_scalar(&self, expr: &Expr) -> Option<Scalar> {
        let scalar = self.scalar_expr(expr)?;
        if let Some(x) = self.eval(&scalar)
            && !x.is_finite()
        {
            let with = self.with_defaults(&scalar);
            self.cx
                .error_spanned_by(expr, format!("value is not finite: it is {x}{with}"));
            return None;
        }
        if let Some(fault) = scalar.fold_fault(self.decls.params.len(), self.decls.joints.len()) {
            self.cx
                .error_spanned_by(expr, format!("this value cannot be computed: {fault}"));
            return None;
        }
        Some(scalar)
    }

    fn name(&self, path: &syn::ExprPath) -> Option<Scalar> {
        let Some(ident) = path.path.get_ident().filter(|_| path.qself.is_none()) else {
            let is_pi = path.path.segments.last().is_some_and(|s| s.ident == PI);
            let msg = if is_pi {
                "write `PI` without a path".to_owned()
            } else {
                format!("paths are not supported; {VALUE_HELP}")
            };
            self.cx.error_spanned_by(path, msg);
            return None;
        };
        if ident == PI {
            return Some(Scalar::Lit(std::f64::consts::PI));
        }
        let name = crate::frontend::naming::name(ident);
        let param = self.decls.param_index.get(&name).copied();
        let joint = self.decls.joint_index.get(&name).copied();
        let is_loop = self.decls.loop_index.contains_key(&name);
        if param.is_none() && joint.is_none() && !is_loop && self.decls.recovered.may_declare(ident)
        {
            return None;
        }
        if let Scope::Follows(owner) = self.scope {
            return self.follows_name(ident, param, joint, owner);
        }
        if param.is_none() && (joint.is_some() || is_loop) {
            // Why: a coordinate anywhere else (a link's COG, a joint's `at`) would make the
            // geometry depend on the motion in ways the tree kinematics does not model.
            let msg = if is_loop {
                format!("`{ident}` is a loop-closing joint, which has no coordinate")
            } else {
                format!(
                    "joint coordinates are only allowed in `follows`; `{ident}` is a joint, \
                     not a parameter"
                )
            };
            self.cx.error_spanned_by(ident, msg);
            return None;
        }
        match (self.scope, param) {
            (Scope::Runtime | Scope::Follows(_), Some(i)) => Some(Scalar::Param(i)),
            (Scope::Runtime | Scope::Follows(_), None) => {
                let mut declared: Vec<(&String, &usize)> = self.decls.param_index.iter().collect();
                declared.sort_by_key(|&(_, i)| *i);
                let msg = if declared.is_empty() {
                    format!("unknown parameter `{ident}`; no parameters are declared")
                } else {
                    let list: Vec<&str> = declared.iter().map(|(n, _)| n.as_str()).collect();
                    format!(
                        "unknown parameter `{ident}`; declared parameters: {}",
                        list.join(", ")
                    )
                };
                self.cx.error_spanned_by(ident, msg);
                None
            }
            // Defaults are plain numbers: a default computed from another parameter's default
            // would silently stop following it once that parameter is changed at runtime.
            (Scope::Const, Some(_)) => {
                self.cx.error_spanned_by(
                    ident,
                    format!(
                        "a parameter default must be a constant; it cannot use parameter `{ident}`"
                    ),
                );
                None
            }
            (Scope::Const, None) => {
                self.cx.error_spanned_by(
                    ident,
                    format!(
                        "unknown name `{ident}`; a parameter default is made of numbers, `PI`, \
                         `+`, `-`, `*`, `/`, parentheses and the functions sin, cos, sqrt, atan2"
                    ),
                );
                None
            }
        }
    }

    /// A name in a `follows` formula: a parameter or the coordinate of an independent joint.
    fn follows_name(
        &self,
        ident: &Ident,
        param: Option<usize>,
        joint: Option<usize>,
        owner: Option<usize>,
    ) -> Option<Scalar> {
        let cx = self.cx;
        match (param, joint) {
            (Some(_), Some(_)) => {
                cx.error_spanned_by(
                    ident,
                    format!(
                        "`{ident}` is both a parameter and a joint; rename one of them to use it \
                         in `follows`"
                    ),
                );
                None
            }
            (Some(i), None) => Some(Scalar::Param(i)),
            (None, Some(j)) if Some(j) == owner => {
                cx.error_spanned_by(
                    ident,
                    format!(
                        "a `follows` formula cannot use its own joint's coordinate `{ident}`; \
                         write it in terms of independent joints"
                    ),
                );
                None
            }
            // Why: one level only, so every dependent coordinate is a closed-form function of
            // the independent ones and no ordering of the formulas is needed.
            (None, Some(j)) if self.decls.follows[j] => {
                cx.error_spanned_by(
                    ident,
                    format!(
                        "joint `{ident}` is itself given by `follows`; a formula may only use \
                         independent coordinates (joints without `follows`)"
                    ),
                );
                None
            }
            (None, Some(j)) => Some(Scalar::Coord(j)),
            (None, None) => {
                if self
                    .decls
                    .loop_index
                    .contains_key(&crate::frontend::naming::name(ident))
                {
                    cx.error_spanned_by(
                        ident,
                        format!(
                            "`{ident}` is a loop-closing joint, which has no coordinate; a \
                             `follows` formula uses tree joints"
                        ),
                    );
                    return None;
                }
                // The names a formula may use: independent joints, then parameters.
                let mut names: Vec<String> = (self.decls.joints.iter())
                    .zip(&self.decls.follows)
                    .filter(|(_, follows)| !**follows)
                    .map(|(j, _)| crate::frontend::naming::name(&j.name))
                    .collect();
                let mut params: Vec<(&String, &usize)> = self.decls.param_index.iter().collect();
                params.sort_by_key(|&(_, i)| *i);
                names.extend(params.into_iter().map(|(n, _)| n.clone()));
                let msg =
                    match closest(&crate::frontend::naming::name(ident), names.iter().cloned()) {
                        Some(guess) => format!("unknown name `{ident}`; did you mean `{guess}`?"),
                        None if names.is_empty() => format!(
                            "unknown name `{ident}`; there are no independent joints or parameters"
                        ),
                        None => format!(
                            "unknown name `{ident}`; a `follows` formula may use: {}",
                            names.join(", ")
                        ),
                    };
                cx.error_spanned_by(ident, msg);
                None
            }
        }
    }

    /// Evaluates with the parameter defaults; `None` if it uses a parameter whose default is
    /// itself in error (that error is reported already).
    /// Coordinates have no default value: a formula using them is not evaluated.
    fn eval(&self, scalar: &Scalar) -> Option<f64> {
        let uses_broken = uses_param(scalar, &|i| !self.table.ok[i]);
        (!uses_broken && !uses_coord(scalar)).then(|| scalar.eval_default(&self.table.params))
    }

    /// " with the parameter defaults" if the value uses a parameter.
    fn with_defaults(&self, scalar: &Scalar) -> &'static str {
        if uses_param(scalar, &|_| true) {
            " with the parameter defaults"
        } else {
            ""
        }
    }
}

fn uses_param(scalar: &Scalar, pred: &dyn Fn(usize) -> bool) -> bool {
    scalar.any_leaf(&|leaf| matches!(leaf, Scalar::Param(i) if pred(*i)))
}

fn uses_coord(scalar: &Scalar) -> bool {
    scalar.any_leaf(&|leaf| matches!(leaf, Scalar::Coord(_)))
}

fn zero2() -> Vec2 {
    [Scalar::Lit(0.0), Scalar::Lit(0.0)]
}

/// The doc comments among `attrs`; any other attribute is an error.
fn doc_strings(cx: &Ctxt, attrs: &[syn::Attribute], on: &str) -> Vec<String> {
    let mut docs = Vec::new();
    for attr in attrs {
        if let syn::Meta::NameValue(nv) = &attr.meta
            && nv.path.is_ident("doc")
            && let Expr::Lit(syn::ExprLit {
                lit: Lit::Str(s), ..
            }) = &nv.value
        {
            docs.push(s.value());
        } else {
            cx.error_spanned_by(attr, format!("only doc comments are allowed on {on}"));
        }
    }
    docs
}

/// A field's entry, as far as it could be matched against the field table.
#[derive(Clone, Copy)]
enum Slot<'a> {
    Missing,
    /// Present but of the wrong shape (reported).
    Invalid,
    Found(&'a ast::Entry),
}

struct Fields<'a> {
    specs: &'static [FieldSpec],
    slots: Vec<Slot<'a>>,
}

impl<'a> Fields<'a> {
    fn slot(&self, name: &str) -> Slot<'a> {
        let i = self.specs.iter().position(|s| s.name == name);
        i.map_or(Slot::Missing, |i| self.slots[i])
    }

    fn entry(&self, name: &str) -> Option<&'a ast::Entry> {
        match self.slot(name) {
            Slot::Found(entry) => Some(entry),
            _ => None,
        }
    }

    /// The value of a `key: value` field and its `:`.
    fn value(&self, name: &str) -> Option<(&'a ast::Value, Span)> {
        match &self.entry(name)?.value {
            EntryValue::Value { colon_token, value } => Some((value, colon_token.span)),
            _ => None,
        }
    }

    /// An optional value field: its value, the default if absent, `None` if malformed.
    fn value_or<T>(
        &self,
        name: &str,
        default: impl FnOnce() -> T,
        check: impl FnOnce(&'a ast::Value, Span) -> Option<T>,
    ) -> Option<T> {
        match self.slot(name) {
            Slot::Missing => Some(default()),
            Slot::Invalid => None,
            Slot::Found(_) => {
                let (value, colon) = self.value(name)?;
                check(value, colon)
            }
        }
    }

    fn block(&self, name: &str) -> Option<&'a ast::Body> {
        match &self.entry(name)?.value {
            EntryValue::Block(body) => Some(body),
            _ => None,
        }
    }
}

/// Matches the entries of a body against `specs`: unknown, duplicate, malformed and missing
/// fields are reported here, and so are the syntax errors of the body and its blocks.
fn fields<'a>(
    cx: &Ctxt,
    owner_kind: &str,
    owner: &Ident,
    body: &'a ast::Body,
    specs: &'static [FieldSpec],
) -> Fields<'a> {
    report_syntax_errors(cx, body);
    let mut slots = vec![Slot::Missing; specs.len()];
    for entry in &body.entries {
        let key = &entry.key;
        let Some(i) = specs.iter().position(|s| key == s.name) else {
            let expected: Vec<&str> = specs.iter().filter(|s| s.listed).map(|s| s.name).collect();
            cx.error_spanned_by(
                key,
                format!(
                    "unknown {owner_kind} field `{key}`; expected one of: {}",
                    expected.join(", ")
                ),
            );
            continue;
        };
        if !matches!(slots[i], Slot::Missing) {
            cx.error_spanned_by(
                key,
                format!(
                    "duplicate field `{key}` in {owner_kind} `{owner}`: it is already given above"
                ),
            );
            continue;
        }
        let shape = match entry.value {
            EntryValue::Value { .. } => Shape::Value,
            EntryValue::Flag => Shape::Flag,
            EntryValue::Block(_) => Shape::Block,
        };
        let wanted = specs[i].shape;
        if shape == wanted {
            slots[i] = Slot::Found(entry);
            continue;
        }
        slots[i] = Slot::Invalid;
        let msg = match wanted {
            Shape::Value => format!("field `{key}` needs a value: `{key}: ...`"),
            Shape::Flag => format!("`{key}` is a flag and takes no value: write `{key}` alone"),
            Shape::Block => {
                format!("`{key}` takes a block: `{key} {{ name: [x, y], ... }}`")
            }
        };
        cx.error_spanned_by(key, msg);
    }
    // With a syntax error in the body, the "missing" field may be the malformed one.
    if body.errors.is_empty() {
        let missing: Vec<String> = specs
            .iter()
            .zip(&slots)
            .filter(|(spec, slot)| spec.required && matches!(slot, Slot::Missing))
            .map(|(spec, _)| format!("`{}`", spec.name))
            .collect();
        if !missing.is_empty() {
            let plural = if missing.len() > 1 { "s" } else { "" };
            cx.error_spanned_by(
                owner,
                format!(
                    "{owner_kind} `{owner}` is missing field{plural} {}",
                    missing.join(", ")
                ),
            );
        }
    }
    Fields { specs, slots }
}

fn report_syntax_errors(cx: &Ctxt, body: &ast::Body) {
    for err in &body.errors {
        cx.syn_error(err.clone());
    }
    for entry in &body.entries {
        if let EntryValue::Block(block) = &entry.value {
            report_syntax_errors(cx, block);
        }
    }
}

fn check_link(values: &Values, link: &ast::Link) -> Option<model::Link> {
    let cx = values.cx;
    let f = fields(cx, "link", &link.name, &link.body, LINK_FIELDS);
    let mass = f
        .value(MASS)
        .and_then(|(v, colon)| values.positive(v, colon, MASS));
    let inertia = f
        .value(INERTIA)
        .and_then(|(v, colon)| values.positive(v, colon, INERTIA));
    let cog = f
        .value(COG)
        .and_then(|(v, colon)| values.vector(v, colon, "`cog`"));
    let points = match f.slot(POINTS) {
        Slot::Missing => Some(Vec::new()),
        Slot::Invalid => None,
        Slot::Found(_) => f.block(POINTS).and_then(|b| check_points(values, link, b)),
    };
    Some(model::Link {
        name: crate::frontend::naming::name(&link.name),
        mass: mass?,
        inertia: inertia?,
        cog: cog?,
        points: points?,
    })
}

fn check_points(values: &Values, link: &ast::Link, body: &ast::Body) -> Option<Vec<model::Point>> {
    let cx = values.cx;
    let mut points = Vec::new();
    let mut ok = true;
    let mut seen: Vec<&Ident> = Vec::new();
    for entry in &body.entries {
        let name = &entry.key;
        if seen.contains(&name) {
            cx.error_spanned_by(
                name,
                format!(
                    "duplicate point `{name}` in link `{}`: it is already declared above",
                    link.name
                ),
            );
            ok = false;
        }
        seen.push(name);
        let EntryValue::Value { colon_token, value } = &entry.value else {
            cx.error_spanned_by(name, format!("expected a point `{name}: [x, y]`"));
            ok = false;
            continue;
        };
        match values.vector(value, colon_token.span, &format!("point `{name}`")) {
            Some(at) => points.push(model::Point {
                name: crate::frontend::naming::name(name),
                at,
            }),
            None => ok = false,
        }
    }
    ok.then_some(points)
}

/// One end of a joint.
#[derive(Clone, Copy, PartialEq, Eq)]
enum End {
    Ground,
    Link(usize),
}

impl End {
    fn link(self) -> Option<usize> {
        match self {
            End::Ground => None,
            End::Link(i) => Some(i),
        }
    }
}

/// What the tree check needs from a joint, plus its model if it is complete.
struct JointOut {
    name: Ident,
    /// `None` if missing or unresolved (already reported).
    parent: Option<End>,
    /// Child link index and the token naming it.
    child: Option<(usize, Ident)>,
    model: Option<model::Joint>,
}

/// What the loop checks need from a loop-closing joint, plus its model if it is complete.
struct LoopOut {
    name: Ident,
    parent: Option<End>,
    child: Option<usize>,
    model: Option<model::LoopJoint>,
}

/// The fields that tree and loop joints share, checked.
struct JointCommon<'a> {
    fields: Fields<'a>,
    kind: Option<JointKind>,
    parent: Option<End>,
    child: Option<(usize, Ident)>,
    at: Option<Vec2>,
    angle: Option<Scalar>,
}

/// Kind, `parent`, `child`, `at`, `angle` and `axis` of a joint (`keyword` `joint`) or a loop
/// joint (`loop`).
fn check_joint_common<'a>(
    values: &Values,
    decls: &Decls,
    joint: &'a ast::Joint,
    keyword: &str,
    excused: &mut [bool],
) -> JointCommon<'a> {
    let cx = values.cx;
    let is_loop = keyword == "loop";
    let kind_name = joint.kind.to_string();
    let prismatic = match kind_name.as_str() {
        REVOLUTE => Some(false),
        PRISMATIC => Some(true),
        "spherical" | "free" => {
            cx.error_spanned_by(
                &joint.kind,
                format!(
                    "a {kind_name} joint is a 3D joint, but this is a planar mechanism: write `spatial;` to use the spatial language (a planar joint is `revolute` or `prismatic`)"
                ),
            );
            None
        }
        _ => {
            let what = if is_loop { "loop joint" } else { "joint" };
            cx.error_spanned_by(
                &joint.kind,
                format!("unknown {what} kind `{kind_name}`; expected `revolute` or `prismatic`"),
            );
            None
        }
    };
    let specs = if is_loop { LOOP_FIELDS } else { JOINT_FIELDS };
    let f = fields(cx, keyword, &joint.name, &joint.body, specs);
    if prismatic == Some(false)
        && let Some(entry) = f.entry(AXIS)
    {
        cx.error_spanned_by(
            &entry.key,
            "`axis` is only valid on a prismatic joint; a revolute joint turns about z",
        );
    }

    let parent = f
        .value(PARENT)
        .and_then(|(v, colon)| link_name(cx, v, colon, PARENT))
        .and_then(|ident| resolve_link(cx, decls, &ident, Role::Parent, excused));
    let child_role = if is_loop {
        Role::LoopChild
    } else {
        Role::Child
    };
    let child = f
        .value(CHILD)
        .and_then(|(v, colon)| link_name(cx, v, colon, CHILD))
        .and_then(|ident| {
            let end = resolve_link(cx, decls, &ident, child_role, excused)?;
            Some((end.link()?, ident))
        });
    let parent_link = match parent {
        Some(End::Link(l)) => Some(l),
        _ => None,
    };
    let at = f.value_or(AT, zero2, |v, colon| {
        let v = named_point(decls, parent_link, v).unwrap_or(v);
        values.vector(v, colon, "`at`")
    });
    let angle = f.value_or(
        ANGLE,
        || Scalar::Lit(0.0),
        |v, colon| values.scalar(v, colon, "`angle`"),
    );
    let kind = match prismatic {
        Some(false) => Some(JointKind::Revolute),
        Some(true) => f
            .value_or(
                AXIS,
                || [Scalar::Lit(1.0), Scalar::Lit(0.0)],
                |v, colon| check_axis(values, v, colon),
            )
            .map(|axis| JointKind::Prismatic { axis }),
        None => None,
    };
    JointCommon {
        fields: f,
        kind,
        parent,
        child,
        at,
        angle,
    }
}

/// A tree joint; `index` is its joint index, `None` for a duplicate.
fn check_joint(
    values: &Values,
    decls: &Decls,
    joint: &ast::Joint,
    index: Option<usize>,
    excused: &mut [bool],
) -> JointOut {
    let cx = values.cx;
    let c = check_joint_common(values, decls, joint, "joint", excused);
    let f = &c.fields;
    let active = f.entry(ACTIVE);
    // Why: a joint with `follows` is not a coordinate of the dynamics, so it has no torque of
    // its own to drive; the actuator belongs on a joint its formula uses.
    if let (Some(active), Some(_)) = (active, f.entry(FOLLOWS)) {
        cx.error_spanned_by(
            &active.key,
            "a joint with `follows` is passive and cannot be `active`; actuate a joint that \
             its formula uses instead",
        );
    }
    let formulas = values.with_scope(Scope::Follows(index));
    let follows = f.value_or(
        FOLLOWS,
        || None,
        |v, colon| formulas.scalar(v, colon, "`follows`").map(Some),
    );

    let model = match (c.kind, c.parent, &c.child, c.at, c.angle, follows) {
        (Some(kind), Some(parent), Some((child, _)), Some(at), Some(angle), Some(follows)) => {
            Some(model::Joint {
                name: crate::frontend::naming::name(&joint.name),
                kind,
                parent: parent.link(),
                child: *child,
                at,
                angle,
                active: active.is_some(),
                follows,
            })
        }
        _ => None,
    };
    JointOut {
        name: joint.name.clone(),
        parent: c.parent,
        child: c.child,
        model,
    }
}

/// A loop-closing joint: the geometry of a tree joint plus `child_at`, and no coordinate.
fn check_loop(values: &Values, decls: &Decls, joint: &ast::Joint, excused: &mut [bool]) -> LoopOut {
    let cx = values.cx;
    let c = check_joint_common(values, decls, joint, "loop", excused);
    let f = &c.fields;
    // Why: the loop joint's angle is not a coordinate (it is implied by the tree's), so there
    // is no generalized force to actuate; a loop can always be cut at another joint.
    if let Some(active) = f.entry(ACTIVE) {
        cx.error_spanned_by(
            &active.key,
            "a loop-closing joint cannot be actuated; cut the loop at a passive joint instead",
        );
    }
    if let Some(follows) = f.entry(FOLLOWS) {
        cx.error_spanned_by(
            &follows.key,
            "a loop-closing joint has no coordinate to follow; give `follows` to the passive \
             tree joints of the loop instead",
        );
    }
    if let Some(independent) = f.entry(INDEPENDENT) {
        cx.error_spanned_by(
            &independent.key,
            "a loop-closing joint is not a coordinate, so it cannot be independent; mark a tree \
             joint `independent`",
        );
    }
    let child_at = f.value_or(CHILD_AT, zero2, |v, colon| {
        let v = named_point(decls, c.child.as_ref().map(|(l, _)| *l), v).unwrap_or(v);
        values.vector(v, colon, "`child_at`")
    });
    if let (Some(End::Link(parent)), Some((child, ident))) = (c.parent, &c.child)
        && parent == *child
    {
        cx.error_spanned_by(
            ident,
            format!(
                "loop `{}` attaches link `{ident}` to itself; a loop-closing joint connects two \
                 different links, or a link and `ground`",
                joint.name
            ),
        );
    }
    let model = match (c.kind, c.parent, &c.child, c.at, child_at, c.angle) {
        (Some(kind), Some(parent), Some((child, _)), Some(at), Some(child_at), Some(angle))
            if parent != End::Link(*child) =>
        {
            Some(model::LoopJoint {
                name: crate::frontend::naming::name(&joint.name),
                kind,
                parent: parent.link(),
                child: *child,
                at,
                child_at,
                angle,
            })
        }
        _ => None,
    };
    LoopOut {
        name: joint.name.clone(),
        parent: c.parent,
        child: c.child.map(|(child, _)| child),
        model,
    }
}

/// `at: e` (and a loop's `child_at: e`) may name a point of the link it is on, declared in its
/// `points { e: [x, y] }`: the point's value, else `None` (the value is read as written).
fn named_point<'a>(
    decls: &Decls<'a>,
    link: Option<usize>,
    v: &ast::Value,
) -> Option<&'a ast::Value> {
    let name: Ident = syn::parse2(v.tokens.clone()).ok()?;
    let link = decls.links.get(link?)?;
    link.body.entries.iter().find_map(|e| match &e.value {
        EntryValue::Block(points) if e.key == POINTS => {
            points.entries.iter().find_map(|p| match &p.value {
                EntryValue::Value { value, .. } if p.key == name => Some(value),
                _ => None,
            })
        }
        _ => None,
    })
}

/// A prismatic axis: a parameter-free axis must not be zero and is normalised here, so that the
/// joint coordinate is a distance. An axis using parameters is kept as written.
fn check_axis(values: &Values, value: &ast::Value, colon: Span) -> Option<Vec2> {
    let expr = values.expr(value, colon, "`axis`")?;
    let axis = values.vector_expr(&expr)?;
    if axis.iter().any(|s| uses_param(s, &|_| true)) {
        return Some(axis);
    }
    let [x, y] = [&axis[0], &axis[1]].map(|s| s.eval_default(&[]));
    let norm = x.hypot(y);
    if norm == 0.0 {
        values
            .cx
            .error_spanned_by(&expr, "a prismatic `axis` must not be the zero vector");
        return None;
    }
    Some([Scalar::Lit(x / norm), Scalar::Lit(y / norm)])
}

/// The single link name of a `parent`/`child` field.
fn link_name(cx: &Ctxt, value: &ast::Value, colon: Span, what: &str) -> Option<Ident> {
    if value.is_empty() {
        cx.error_at(colon, format!("missing value for `{what}`"));
        return None;
    }
    match syn::parse2::<Ident>(value.tokens.clone()) {
        Ok(ident) => Some(ident),
        Err(_) => {
            cx.error_spanned_by(
                &value.tokens,
                format!("expected a link name or `{GROUND}` for `{what}`"),
            );
            None
        }
    }
}

/// Which end of which joint a link name is for.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Role {
    Parent,
    /// The child of a tree joint: this joint connects it.
    Child,
    /// The child of a loop-closing joint: it must be a link, but the loop does not connect it.
    LoopChild,
}

fn resolve_link(
    cx: &Ctxt,
    decls: &Decls,
    ident: &Ident,
    role: Role,
    excused: &mut [bool],
) -> Option<End> {
    if ident == GROUND {
        let msg = match role {
            Role::Parent => return Some(End::Ground),
            Role::Child => "`ground` cannot be a child: it is the fixed base; name a link",
            // A loop joint's ends are interchangeable (swap `at` and `child_at`).
            Role::LoopChild => {
                "`ground` cannot be the child of a loop joint; make it the `parent` (and swap \
                 `at` and `child_at`)"
            }
        };
        cx.error_spanned_by(ident, msg);
        return None;
    }
    if let Some(&i) = decls.link_index.get(&crate::frontend::naming::name(ident)) {
        return Some(End::Link(i));
    }
    if decls.recovered.may_declare(ident) {
        return None;
    }
    let name = crate::frontend::naming::name(ident);
    let msg = match closest(&name, decls.link_names()) {
        Some(guess) => {
            // That link is most likely the intended child: don't also call it unconnected.
            if role == Role::Child {
                excused[decls.link_index[&guess]] = true;
            }
            format!("unknown link `{name}`; did you mean `{guess}`?")
        }
        None => {
            let mut names: Vec<String> = decls.link_names().collect();
            if role == Role::Parent {
                names.insert(0, GROUND.to_owned());
            }
            if names.is_empty() {
                format!("unknown link `{name}`; no links are declared")
            } else {
                format!(
                    "unknown link `{name}`; expected one of: {}",
                    names.join(", ")
                )
            }
        }
    };
    cx.error_spanned_by(ident, msg);
    None
}

/// Pass 3: one parent joint per link, no cycles, every link connected to `ground`.
///
/// Returns the parent-first joint order and each link's parent joint, or `None` if the tree is
/// incomplete (always with an error reported, here or earlier).
fn check_tree(
    cx: &Ctxt,
    decls: &Decls,
    joints: &[Option<JointOut>],
    loops: &[Option<LoopOut>],
    excused: &[bool],
    any_joint: bool,
) -> Option<(Vec<usize>, Vec<usize>)> {
    let n = decls.links.len();
    let mut parent_joint: Vec<Option<usize>> = vec![None; n];
    // Joints the walk up the tree must stop at: their parent is unknown or meaningless.
    let mut broken = vec![false; joints.len()];
    for (j, joint) in joints.iter().enumerate() {
        let Some(joint) = joint else { continue };
        if joint.parent.is_none() {
            broken[j] = true;
        }
        let Some((child, child_ident)) = &joint.child else {
            continue;
        };
        if joint.parent == Some(End::Link(*child)) {
            cx.error_spanned_by(
                child_ident,
                format!(
                    "joint `{}` attaches link `{child_ident}` to itself",
                    joint.name
                ),
            );
            broken[j] = true;
        }
        match parent_joint[*child] {
            // Why only one: a second parent closes a kinematic loop, whose joint is not a
            // coordinate but two constraints: that is what `loop` declares.
            Some(first) => {
                let first = joints[first]
                    .as_ref()
                    .map_or(String::new(), |j| crate::frontend::naming::name(&j.name));
                cx.error_spanned_by(
                    child_ident,
                    format!(
                        "link `{child_ident}` already has parent joint `{first}`; a tree joint \
                         must be the only parent of its child: to close a loop, declare `loop \
                         {}` instead, with the point on the child as `child_at`",
                        joint.name
                    ),
                );
            }
            None => parent_joint[*child] = Some(j),
        }
    }

    let parent_link = |j: usize| match joints[j].as_ref().and_then(|j| j.parent) {
        Some(End::Link(p)) if !broken[j] => Some(p),
        _ => None,
    };

    // Walk up from every link; a link seen twice on one walk closes a cycle.
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        OnPath,
        Done,
    }
    let mut mark = vec![Mark::New; n];
    for start in 0..n {
        let mut path = Vec::new();
        let mut link = start;
        loop {
            match mark[link] {
                Mark::Done => break,
                Mark::OnPath => {
                    let from = path.iter().position(|&l| l == link).unwrap_or(0);
                    report_cycle(cx, decls, joints, &parent_joint, &path[from..]);
                    break;
                }
                Mark::New => {}
            }
            mark[link] = Mark::OnPath;
            path.push(link);
            match parent_joint[link].and_then(parent_link) {
                Some(p) => link = p,
                None => break,
            }
        }
        for l in path {
            mark[l] = Mark::Done;
        }
    }

    if any_joint && !decls.recovered.joint {
        // A link held only by loop joints: say why that is not enough.
        let mut in_loop = vec![false; n];
        for l in loops.iter().flatten() {
            let ends = [l.parent.and_then(End::link), l.child];
            for link in ends.into_iter().flatten() {
                in_loop[link] = true;
            }
        }
        for (l, link) in decls.links.iter().enumerate() {
            if parent_joint[l].is_none() && !excused[l] {
                let hint = if in_loop[l] {
                    "; a `loop` constrains links already in the tree, so it also needs a tree \
                     `joint`"
                } else {
                    ""
                };
                cx.error_spanned_by(
                    &link.name,
                    format!(
                        "link `{}` is not connected: no joint has it as child{hint}",
                        link.name
                    ),
                );
            }
        }
    }

    if cx.error_count() > 0 {
        return None;
    }
    let parent_joint: Vec<usize> = parent_joint.into_iter().collect::<Option<_>>()?;
    // Parent-first order, otherwise declaration order: each joint is preceded by the not yet
    // placed joints above it.
    let mut placed = vec![false; joints.len()];
    let mut topo = Vec::with_capacity(joints.len());
    for j in 0..joints.len() {
        let mut chain = Vec::new();
        let mut next = Some(j);
        while let Some(k) = next
            && !placed[k]
        {
            placed[k] = true;
            chain.push(k);
            next = parent_link(k).map(|p| parent_joint[p]);
        }
        topo.extend(chain.into_iter().rev());
    }
    Some((topo, parent_joint))
}

/// Reports a cycle at its first-declared joint. `cycle` lists links child-first: each link's
/// parent joint has the next link as parent, and the last link's has the first.
fn report_cycle(
    cx: &Ctxt,
    decls: &Decls,
    joints: &[Option<JointOut>],
    parent_joint: &[Option<usize>],
    cycle: &[usize],
) {
    let Some((pos, joint)) = cycle
        .iter()
        .enumerate()
        .filter_map(|(pos, &l)| Some((pos, parent_joint[l]?)))
        .min_by_key(|&(_, j)| j)
    else {
        return;
    };
    let Some(joint) = &joints[joint] else { return };
    // Parent → child, starting at the reported joint's parent.
    let len = cycle.len();
    let names: Vec<String> = (0..=len)
        .map(|k| {
            decls.links[cycle[(pos + 1 + len * 2 - k) % len]]
                .name
                .to_string()
        })
        .collect();
    cx.error_spanned_by(
        &joint.name,
        format!(
            "joint `{}` is part of a cycle that never reaches `ground`: {}",
            joint.name,
            names.join(" → ")
        ),
    );
}

/// Every loop must close a cycle of at least two tree joints.
///
/// Why: with one tree joint between its two links, a loop joint's two constraints either lock
/// that joint or repeat it (the same pivot twice): either way `Φ_p` is singular, which the
/// mobility count cannot see.
fn check_loop_spans(
    cx: &Ctxt,
    joints: &[Option<JointOut>],
    loops: &[Option<LoopOut>],
    parent_joint: &[usize],
) {
    // The tree joints from a link down to the ground.
    let path = |end: End| {
        let mut path = Vec::new();
        let mut link = end.link();
        while let Some(l) = link {
            let j = parent_joint[l];
            path.push(j);
            link = joints[j].as_ref().and_then(|j| j.parent?.link());
        }
        path
    };
    for l in loops.iter().flatten() {
        let (Some(parent), Some(child)) = (l.parent, l.child) else {
            continue;
        };
        let (a, b) = (path(parent), path(End::Link(child)));
        let mut cycle: Vec<usize> = a.iter().filter(|j| !b.contains(j)).copied().collect();
        cycle.extend(b.iter().filter(|j| !a.contains(j)));
        if let [only] = cycle[..]
            && let Some(joint) = &joints[only]
        {
            cx.error_spanned_by(
                &l.name,
                format!(
                    "loop `{}` closes a cycle through the single tree joint `{}`: it would lock \
                     or duplicate that joint; a loop joint connects links at least two tree \
                     joints apart",
                    l.name, joint.name
                ),
            );
        }
    }
}

/// Pass 4: closure mode, degrees of freedom and independent coordinates.
///
/// - no loops and no `follows`: [`Closure::Tree`], every joint is a coordinate;
/// - some `follows`: [`Closure::Explicit`]; with loops, one `follows` per constrained direction
///   (2 per loop joint); dof = joints − `follows`, the joints without `follows` independent;
/// - loops without `follows`: [`Closure::Implicit`]; dof = joints − 2·loops + `redundant`
///   (Grübler's planar count, less the rows that depend on the others where the loops close,
///   found by [`crate::rank`] on the resolved mechanism); the joints marked `independent` are the
///   independent coordinates (exactly `dof` of them; the actuators, `active`, may then be any
///   number, none for a passive mechanism), else the first `dof` active joints, so there must be
///   at least `dof` of them.
///
/// Counts only the declarations, so it runs alongside other errors; `None` (with an error
/// reported, here or before) when the counts are unreliable or the mechanism cannot move.
fn check_mobility(
    cx: &Ctxt,
    decls: &Decls,
    redundant: usize,
) -> Option<(Closure, usize, Vec<usize>)> {
    let bodies = decls.joints.iter().chain(&decls.loops);
    let unreliable = decls.recovered.joint
        || decls.recovered.loops
        || decls.duplicate_joint
        || bodies.clone().any(|j| !j.body.errors.is_empty());
    // No joints at all is reported already.
    if unreliable || decls.joints.is_empty() {
        return None;
    }
    let (n, loops) = (decls.joints.len(), decls.loops.len());
    let follows = decls.follows.iter().filter(|f| **f).count();
    let closure = if follows > 0 {
        Closure::Explicit
    } else if loops > 0 {
        Closure::Implicit
    } else {
        Closure::Tree
    };
    let s = |k: usize| if k == 1 { "" } else { "s" };
    if closure == Closure::Explicit && loops > 0 && follows != 2 * loops {
        cx.error_spanned_by(
            &decls.loops[0].name,
            format!(
                "explicit closure needs one `follows` per constrained direction: 2 per loop \
                 joint, found {follows} for {loops} loop{}",
                s(loops)
            ),
        );
        return None;
    }
    let constraints = if closure == Closure::Implicit {
        2 * loops - redundant.min(2 * loops)
    } else {
        follows
    };
    // How the constraints were counted, for the messages.
    let counted = if redundant > 0 {
        format!("2 × {loops} loop constraints, {redundant} of them redundant where the loops close")
    } else {
        format!("2 × {loops} loop constraints")
    };
    let Some(dof) = n.checked_sub(constraints).filter(|&d| d > 0) else {
        // Immobile even without the redundant rows: every row counted.
        let constraints = if closure == Closure::Implicit {
            2 * loops
        } else {
            follows
        };
        let dof = n as isize - constraints as isize;
        let dof = if dof < 0 {
            format!("−{}", -dof)
        } else {
            dof.to_string()
        };
        if let Some(last) = decls.loops.last() {
            cx.error_spanned_by(
                &last.name,
                format!(
                    "the loops leave the mechanism immobile: {n} joint coordinate{} − 2 × \
                     {loops} loop constraints = {dof} degrees of freedom",
                    s(n)
                ),
            );
        } else if let Some(j) = decls.joints.last() {
            // Explicit without loops: every joint follows a formula of no coordinate.
            cx.error_spanned_by(
                &j.name,
                "every joint has `follows`, so the mechanism has no independent coordinate; \
                 remove `follows` from at least one joint",
            );
        }
        return None;
    };
    let marked: Vec<usize> = (0..n)
        .filter(|&j| has_field(&decls.joints[j].body, INDEPENDENT))
        .collect();
    let flag = |j: usize| {
        decls.joints[j]
            .body
            .entries
            .iter()
            .find(|e| e.key == INDEPENDENT)
            .map(|e| &e.key)
    };
    if closure != Closure::Implicit
        && let Some(key) = marked.first().and_then(|&j| flag(j))
    {
        // Why: without run-time loops the coordinates are fixed by the definition (every joint
        // of a tree, the joints without `follows` of an explicit closure).
        cx.error_spanned_by(
            key,
            if closure == Closure::Tree {
                "`independent` chooses the coordinates of a closed loop; this mechanism has no \
                 loops, so every joint is a coordinate already"
            } else {
                "`independent` chooses the coordinates of a loop closed at run time; with \
                 `follows`, the joints without `follows` are the independent ones"
            },
        );
        return None;
    }
    let independent: Vec<usize> = match closure {
        Closure::Tree => (0..n).collect(),
        Closure::Explicit => (0..n).filter(|&j| !decls.follows[j]).collect(),
        Closure::Implicit if !marked.is_empty() => {
            if marked.len() != dof {
                let at = if marked.len() > dof {
                    flag(marked[dof])
                } else {
                    flag(*marked.last().expect("not empty"))
                };
                if let Some(key) = at {
                    cx.error_spanned_by(
                        key,
                        format!(
                            "the mechanism has {dof} degree{} of freedom ({n} joint coordinate{} \
                             − {counted}) but {} joint{} marked `independent`; \
                             mark exactly {dof}",
                            s(dof),
                            s(n),
                            marked.len(),
                            s(marked.len())
                        ),
                    );
                }
                return None;
            }
            marked
        }
        Closure::Implicit => {
            let active: Vec<usize> = (0..n)
                .filter(|&j| has_field(&decls.joints[j].body, ACTIVE))
                .collect();
            if active.len() < dof {
                let actuated = match active.len() {
                    0 => "no actuated joint".to_owned(),
                    k => format!("only {k} actuated joint{}", s(k)),
                };
                // At a joint the user may mark `active` (there is one: fewer than n active).
                let passive = (0..n).find(|j| !active.contains(j)).unwrap_or(0);
                cx.error_spanned_by(
                    &decls.joints[passive].name,
                    format!(
                        "the mechanism has {dof} degree{} of freedom but {actuated}; mark more \
                         joints `active`, or choose its coordinates with `independent` (for a \
                         passive or underactuated mechanism)",
                        s(dof)
                    ),
                );
                return None;
            }
            active[..dof].to_vec()
        }
    };
    Some((closure, dof, independent))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frontend::suggest::edit_distance;
    use crate::value::Func;
    use proc_macro2::TokenStream;

    fn mechanism(tokens: TokenStream) -> Mechanism {
        let def = syn::parse2::<ast::Definition>(tokens).expect("parses");
        match check(&def) {
            Ok(mech) => mech,
            Err(err) => panic!("unexpected errors: {:?}", messages(err)),
        }
    }

    fn messages(err: syn::Error) -> Vec<String> {
        err.into_iter().map(|e| e.to_string()).collect()
    }

    fn errors(tokens: TokenStream) -> Vec<String> {
        let def = syn::parse2::<ast::Definition>(tokens).expect("parses");
        match check(&def) {
            Ok(_) => panic!("expected errors"),
            Err(err) => messages(err),
        }
    }

    /// A valid arm to start error cases from.
    fn two_link() -> TokenStream {
        quote! {
            /// The paper's Fig. 4(a) two-link arm.
            pub struct TwoLink;

            /// Gravity, m/s².
            param g = 9.81;
            param m = 1.54e-2;

            gravity: [0.0, -g];

            link link1 { mass: m, inertia: 1.29e-5, cog: [0.05, 0.0], points { tip: [0.10, 0.0] } }
            link link2 { mass: m, inertia: 1.29e-5, cog: [0.05, 0.0], }

            /// Shoulder.
            joint th1: revolute { parent: ground, child: link1, at: [0.0, 0.0], active }
            joint th2: revolute { parent: link1, child: link2, at: [0.10, 0.0], active }
        }
    }

    #[test]
    fn resolves_the_two_link_arm() {
        let mech = mechanism(two_link());
        assert_eq!(mech.name, "TwoLink");
        assert_eq!(mech.vis.to_string(), "pub");
        assert!(mech.attrs.to_string().contains("two-link arm"));
        assert_eq!(mech.params.len(), 2);
        assert_eq!(mech.params[0].name, "g");
        assert_eq!(mech.params[0].default, 9.81);
        assert_eq!(mech.params[0].docs, [" Gravity, m/s²."]);
        assert_eq!(mech.params[1].default, 1.54e-2);
        assert!(mech.params[1].docs.is_empty());
        assert_eq!(
            mech.gravity,
            [Scalar::Lit(0.0), Scalar::Neg(Box::new(Scalar::Param(0)))]
        );

        let names: Vec<&str> = mech.links.iter().map(|l| l.name.as_str()).collect();
        assert_eq!(names, ["link1", "link2"]);
        let l1 = &mech.links[0];
        assert_eq!(l1.mass, Scalar::Param(1));
        assert_eq!(l1.inertia, Scalar::Lit(1.29e-5));
        assert_eq!(l1.cog, [Scalar::Lit(0.05), Scalar::Lit(0.0)]);
        assert_eq!(l1.points.len(), 1);
        assert_eq!(l1.points[0].name, "tip");
        assert_eq!(l1.points[0].at, [Scalar::Lit(0.10), Scalar::Lit(0.0)]);
        assert!(mech.links[1].points.is_empty());

        let (th1, th2) = (&mech.joints[0], &mech.joints[1]);
        assert_eq!(mech.joints.len(), 2);
        assert_eq!(th1.name, "th1");
        assert_eq!(th1.kind, JointKind::Revolute);
        assert_eq!(th1.parent, None);
        assert_eq!(th1.child, 0);
        assert_eq!(th1.angle, Scalar::Lit(0.0));
        assert!(th1.active);
        assert_eq!(th2.parent, Some(0));
        assert_eq!(th2.child, 1);
        assert_eq!(th2.at, [Scalar::Lit(0.10), Scalar::Lit(0.0)]);
        assert_eq!(mech.topo, [0, 1]);
        assert_eq!(mech.parent_joint, [0, 1]);
        assert!(mech.loops.is_empty());
        assert_eq!(mech.closure, Closure::Tree);
        assert_eq!(mech.dof, 2);
        assert_eq!(mech.independent, [0, 1]);
        assert!(mech.joints.iter().all(|j| j.follows.is_none()));
    }

    #[test]
    fn applies_defaults() {
        let mech = mechanism(quote! {
            struct Slider;
            link cart { mass: 2, inertia: 1, cog: [0, 0] }
            link pole { mass: 1, inertia: 0.5, cog: [0, 0.5] }
            joint x: prismatic { parent: ground, child: cart }
            joint phi: revolute { parent: cart, child: pole, angle: 0.5 * PI }
        });
        assert!(mech.attrs.is_empty());
        assert!(mech.vis.is_empty());
        assert!(mech.params.is_empty());
        assert_eq!(mech.gravity, zero2());
        // Integer literals are accepted as numbers.
        assert_eq!(mech.links[0].mass, Scalar::Lit(2.0));
        let x = &mech.joints[0];
        assert_eq!(
            x.kind,
            JointKind::Prismatic {
                axis: [Scalar::Lit(1.0), Scalar::Lit(0.0)]
            }
        );
        assert_eq!(x.at, zero2());
        assert_eq!(x.angle, Scalar::Lit(0.0));
        assert!(!x.active);
        assert_eq!(
            mech.joints[1].angle,
            Scalar::Mul(
                Box::new(Scalar::Lit(0.5)),
                Box::new(Scalar::Lit(std::f64::consts::PI))
            )
        );
    }

    #[test]
    fn normalises_a_literal_axis() {
        let mech = mechanism(quote! {
            struct S;
            param a = 1.0;
            link l { mass: 1, inertia: 1, cog: [0, 0] }
            link k { mass: 1, inertia: 1, cog: [0, 0] }
            joint j: prismatic { parent: ground, child: l, axis: [3, -4] }
            joint i: prismatic { parent: l, child: k, axis: [a, 0] }
        });
        let axes: Vec<&JointKind> = mech.joints.iter().map(|j| &j.kind).collect();
        assert_eq!(
            axes,
            [
                &JointKind::Prismatic {
                    axis: [Scalar::Lit(0.6), Scalar::Lit(-0.8)]
                },
                &JointKind::Prismatic {
                    axis: [Scalar::Param(0), Scalar::Lit(0.0)]
                },
            ]
        );
    }

    #[test]
    fn orders_joints_parent_first() {
        // Declared child-first, and the links in yet another order.
        let mech = mechanism(quote! {
            struct Tree;
            link c { mass: 1, inertia: 1, cog: [0, 0] }
            link b { mass: 1, inertia: 1, cog: [0, 0] }
            link a { mass: 1, inertia: 1, cog: [0, 0] }
            link d { mass: 1, inertia: 1, cog: [0, 0] }
            joint jc: revolute { parent: b, child: c }
            joint jd: revolute { parent: a, child: d }
            joint jb: revolute { parent: a, child: b }
            joint ja: revolute { parent: ground, child: a }
        });
        let names: Vec<&str> = mech
            .topo
            .iter()
            .map(|&j| mech.joints[j].name.as_str())
            .collect();
        assert_eq!(names, ["ja", "jb", "jc", "jd"]);
        assert_eq!(mech.topo, [3, 2, 0, 1]);
        // Links c, b, a, d have parent joints jc, jb, ja, jd.
        assert_eq!(mech.parent_joint, [0, 2, 3, 1]);
        assert_eq!(mech.joints[0].parent, Some(1));
        assert_eq!(mech.joints[0].child, 0);
    }

    #[test]
    fn items_come_in_any_order() {
        let mech = mechanism(quote! {
            pub(crate) struct S;
            joint j: revolute { child: l, parent: ground, active, at: [0, h] }
            link l { cog: [0, 0], inertia: m / 12, mass: m }
            param m = 2;
            param h = -(1 + 1) / 4;
        });
        assert_eq!(mech.vis.to_string(), "pub (crate)");
        assert_eq!(mech.params[1].default, -0.5);
        assert_eq!(
            mech.links[0].inertia,
            Scalar::Div(Box::new(Scalar::Param(0)), Box::new(Scalar::Lit(12.0)))
        );
        assert_eq!(mech.joints[0].at, [Scalar::Lit(0.0), Scalar::Param(1)]);
    }

    #[test]
    fn unknown_parameter() {
        let mut tokens = two_link();
        tokens.extend(quote! {
            link link3 { mass: m3, inertia: 1, cog: [0, 0] }
            joint th3: revolute { parent: link2, child: link3 }
        });
        assert_eq!(
            errors(tokens),
            ["unknown parameter `m3`; declared parameters: g, m"]
        );
    }

    #[test]
    fn unsupported_values() {
        let errs = errors(quote! {
            struct S;
            param p = "one";
            param q = g;
            param g = 1;
            link l { mass: exp(1.0), inertia: 2 % 3, cog: [std::f64::consts::PI, x.abs()] }
            joint j: revolute { parent: ground, child: l, angle: 1.0f32 }
        });
        assert_eq!(
            errs,
            [
                format!("expected a number, found `\"one\"`; {VALUE_HELP}"),
                "a parameter default must be a constant; it cannot use parameter `g`".to_owned(),
                "unknown function `exp`; the functions are sin, cos, sqrt and atan2".to_owned(),
                format!("operator `%` is not supported; {VALUE_HELP}"),
                "write `PI` without a path".to_owned(),
                format!("method calls are not supported; {VALUE_HELP}"),
                "remove the type suffix: values are plain numbers".to_owned(),
            ]
        );
    }

    #[test]
    fn wrong_vector_lengths() {
        let errs = errors(quote! {
            struct S;
            gravity: [0.0, -9.81, 0.0];
            link l { mass: 1, inertia: 1, cog: [0.05], points { p: 1.0, q: [[1, 2], 3] } }
            joint j: revolute { parent: ground, child: l, at: [], angle: [1, 2] }
        });
        assert_eq!(
            errs,
            [
                "expected a planar vector [x, y] (2 elements), found 3",
                "expected a planar vector [x, y] (2 elements), found 1",
                "expected a planar vector [x, y]",
                "expected a scalar, found a vector",
                "expected a planar vector [x, y] (2 elements), found 0",
                "expected a scalar, found a vector",
            ]
        );
    }

    #[test]
    fn non_positive_and_non_finite_values() {
        let errs = errors(quote! {
            struct S;
            param m = 0.0;
            param big = 1e400;
            link a { mass: 0, inertia: -1.5e-3, cog: [0, 0] }
            link b { mass: m, inertia: 1 / m, cog: [0, 1 / 0] }
            link c { mass: big, inertia: 1, cog: [0, 0] }
            joint ja: revolute { parent: ground, child: a }
            joint jb: revolute { parent: a, child: b }
            joint jc: revolute { parent: b, child: c }
        });
        assert_eq!(
            errs,
            [
                "value is not finite: it is inf",
                "mass must be positive, found 0",
                "inertia must be positive, found -0.0015",
                "mass must be positive, found 0 with the parameter defaults",
                "value is not finite: it is inf with the parameter defaults",
                "value is not finite: it is inf",
                // `c` uses the broken `big`: no second error for it.
            ]
        );
    }

    #[test]
    fn zero_axis_and_axis_on_revolute() {
        let errs = errors(quote! {
            struct S;
            link a { mass: 1, inertia: 1, cog: [0, 0] }
            link b { mass: 1, inertia: 1, cog: [0, 0] }
            joint ja: prismatic { parent: ground, child: a, axis: [0.0, 0] }
            joint jb: revolute { parent: a, child: b, axis: [1, 0] }
        });
        assert_eq!(
            errs,
            [
                "a prismatic `axis` must not be the zero vector",
                "`axis` is only valid on a prismatic joint; a revolute joint turns about z",
            ]
        );
    }

    #[test]
    fn unknown_links_suggest_a_close_name() {
        let mut tokens = two_link();
        tokens.extend(quote! {
            link link3 { mass: 1, inertia: 1, cog: [0, 0] }
            joint th3: revolute { parent: lnik2, child: link3 }
            joint th4: revolute { parent: link1, child: elbow }
            joint th5: revolute { parent: link1, child: lik3 }
        });
        assert_eq!(
            errors(tokens),
            [
                "unknown link `lnik2`; did you mean `link2`?",
                "unknown link `elbow`; expected one of: link1, link2, link3",
                "unknown link `lik3`; did you mean `link3`?",
            ]
        );
    }

    #[test]
    fn ground_is_reserved() {
        let errs = errors(quote! {
            struct S;
            link ground { mass: 1, inertia: 1, cog: [0, 0] }
            link a { mass: 1, inertia: 1, cog: [0, 0] }
            joint j: revolute { parent: ground, child: a }
            joint k: revolute { parent: a, child: ground }
        });
        assert_eq!(
            errs,
            [
                "`ground` is the fixed base and cannot name a link; choose another name",
                "`ground` cannot be a child: it is the fixed base; name a link",
            ]
        );
    }

    #[test]
    fn duplicates() {
        let errs = errors(quote! {
            struct S;
            param g = 1;
            param g = 2;
            param PI = 3;
            gravity: [0, -g];
            gravity: [0, 0];
            link a { mass: 1, inertia: 1, cog: [0, 0], mass: 2, points { p: [0, 0], p: [1, 0] } }
            link a { mass: 1, inertia: 1, cog: [0, 0] }
            joint j: revolute { parent: ground, child: a, active, active }
            joint j: revolute { parent: ground, child: a }
        });
        assert_eq!(
            errs,
            [
                "duplicate parameter `g`: `param g` is already declared above",
                "`PI` is the constant π and cannot name a parameter",
                "duplicate `gravity`: it is already given above",
                "duplicate field `mass` in link `a`: it is already given above",
                "duplicate point `p` in link `a`: it is already declared above",
                "duplicate link `a`: `link a` is already declared above",
                "duplicate field `active` in joint `j`: it is already given above",
                "duplicate joint `j`: `joint j` is already declared above",
            ]
        );
    }

    #[test]
    fn missing_and_unknown_fields() {
        let errs = errors(quote! {
            struct S;
            link a { mas: 1, cog: [0, 0] }
            link b { inertia: 1 }
            joint j: revolve { parent: ground, child: a, actve }
            joint k: revolute { child: b, at: }
        });
        assert_eq!(
            errs,
            [
                "unknown link field `mas`; expected one of: mass, inertia, cog, points",
                "link `a` is missing fields `mass`, `inertia`",
                "link `b` is missing fields `mass`, `cog`",
                "unknown joint kind `revolve`; expected `revolute` or `prismatic`",
                "unknown joint field `actve`; expected one of: parent, child, at, angle, axis, \
                 active, independent, follows",
                "joint `k` is missing field `parent`",
                "missing value for `at`",
            ]
        );
    }

    #[test]
    fn wrong_field_shapes() {
        let errs = errors(quote! {
            struct S;
            link a { mass, inertia { }, cog: [0, 0], points: [1, 0] }
            joint j: revolute { parent: ground, child: a, active: true }
            joint k: revolute { parent: a + 1, child: b c }
        });
        assert_eq!(
            errs,
            [
                "field `mass` needs a value: `mass: ...`",
                "field `inertia` needs a value: `inertia: ...`",
                "`points` takes a block: `points { name: [x, y], ... }`",
                "`active` is a flag and takes no value: write `active` alone",
                "expected a link name or `ground` for `parent`",
                "expected a link name or `ground` for `child`",
            ]
        );
    }

    #[test]
    fn second_parent_of_a_link() {
        let mut tokens = two_link();
        tokens.extend(quote! {
            joint th3: revolute { parent: ground, child: link2 }
        });
        assert_eq!(
            errors(tokens),
            [
                "link `link2` already has parent joint `th2`; a tree joint must be the only \
                 parent of its child: to close a loop, declare `loop th3` instead, with the \
                 point on the child as `child_at`"
            ]
        );
    }

    #[test]
    fn cycles_and_unconnected_links() {
        let errs = errors(quote! {
            struct S;
            link a { mass: 1, inertia: 1, cog: [0, 0] }
            link b { mass: 1, inertia: 1, cog: [0, 0] }
            link c { mass: 1, inertia: 1, cog: [0, 0] }
            link d { mass: 1, inertia: 1, cog: [0, 0] }
            link e { mass: 1, inertia: 1, cog: [0, 0] }
            link f { mass: 1, inertia: 1, cog: [0, 0] }
            joint jb: revolute { parent: c, child: b }
            joint jc: revolute { parent: a, child: c }
            joint ja: revolute { parent: b, child: a }
            joint jd: revolute { parent: ground, child: d }
            joint je: revolute { parent: e, child: e }
            // `f` hangs from nothing.
        });
        assert_eq!(
            errs,
            [
                "joint `je` attaches link `e` to itself",
                "joint `jb` is part of a cycle that never reaches `ground`: c → b → a → c",
                "link `f` is not connected: no joint has it as child",
            ]
        );
    }

    #[test]
    fn no_joints() {
        let errs = errors(quote! {
            struct Empty;
            link a { mass: 1, inertia: 1, cog: [0, 0] }
        });
        assert_eq!(
            errs,
            ["mechanism `Empty` has no joints; add at least one `joint`"]
        );
    }

    #[test]
    fn attributes() {
        let errs = errors(quote! {
            #[derive(Clone)]
            /// Docs are fine.
            struct S;
            #[allow(unused)]
            param g = 1;
            #[inline]
            link a { mass: 1, inertia: 1, cog: [0, 0] }
            joint j: revolute { parent: ground, child: a }
        });
        assert_eq!(
            errs,
            [
                "the derives of a mechanism struct are generated; remove this attribute",
                "only doc comments are allowed on a parameter",
                "only doc comments are allowed on a link",
            ]
        );
    }

    #[test]
    fn reports_every_problem_at_once() {
        let errs = errors(quote! {
            pub struct Broken;
            param g = 9.81;
            link link1 { mass: 0, inertia: 1.29e-5, cog: [0.05, 0.0, 0.0] }
            link link2 { mas: 1, inertia: 1, cog: [0, 0] }
            lnk link3 { }
            joint th1: revolute { parent: ground, child: link1 }
            joint th2: revolute { parent: lnk1, child: link2, angle: gg }
        });
        assert_eq!(
            errs,
            [
                "mass must be positive, found 0",
                "expected a planar vector [x, y] (2 elements), found 3",
                "unknown link field `mas`; expected one of: mass, inertia, cog, points",
                "link `link2` is missing field `mass`",
                "unknown item `lnk`; expected one of: param, gravity, link, joint, loop",
                "unknown link `lnk1`; did you mean `link1`?",
                "unknown parameter `gg`; declared parameters: g",
            ]
        );
    }

    #[test]
    fn syntax_errors_do_not_cause_missing_field_errors() {
        let errs = errors(quote! {
            struct S;
            link a { mass = 1, inertia: 1, cog: [0, 0] }
            joint j: revolute { parent: ground, child: a }
        });
        assert_eq!(errs, ["expected `:` after field name `mass`"]);
    }

    #[test]
    fn malformed_items_do_not_cascade() {
        // The malformed link, parameter and joint would have declared `upper`, `m` and the
        // parent of `lower`: no "unknown link", "unknown parameter" or "not connected".
        let errs = errors(quote! {
            struct S;
            link upper mass: m, inertia: 1, cog: [0, 0];
            param m 1.0;
            link lower { mass: m, inertia: 1, cog: [0, 0] }
            joint shoulder: revolute { parent: ground, child: upper }
            joint elbow revolute { parent: upper, child: lower }
        });
        assert_eq!(
            errs,
            ["expected curly braces", "expected `=`", "expected `:`"]
        );
        // A malformed item without a name hides every unknown name.
        let errs = errors(quote! {
            struct S;
            link 7 { }
            link a { mass: q, inertia: 1, cog: [0, 0] }
            joint j: revolute { parent: ground, child: b }
        });
        assert_eq!(errs, ["expected identifier"]);
    }

    #[test]
    fn missing_separator_between_fields() {
        let errs = errors(quote! {
            struct S;
            link a { mass: 1 inertia: 1, cog: [0, 0] }
            joint j: revolute { parent: ground, child: a }
        });
        assert_eq!(errs, ["expected `,` between fields"]);
    }

    fn lit2(x: f64, y: f64) -> Vec2 {
        [Scalar::Lit(x), Scalar::Lit(y)]
    }

    /// The issue's four-bar (Fig. 4b): pivots A = (0, 0) and D = (0.2, 0), crank AB, coupler
    /// BC, rocker DC, cut at C. `extra` goes into the body of `A` (e.g. `, active`).
    fn four_bar(extra: TokenStream) -> TokenStream {
        quote! {
            pub struct FourBar;
            param g = 9.81;
            gravity: [0.0, -g];
            link crank { mass: 0.628, inertia: 2.11e-3, cog: [0.1, 0.0] }
            link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.1, 0.0] }
            link rocker { mass: 0.628, inertia: 2.11e-3, cog: [0.1, 0.0] }
            joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0] #extra }
            joint B: revolute { parent: crank, child: coupler, at: [0.2, 0.0] }
            joint D: revolute { parent: ground, child: rocker, at: [0.2, 0.0], active }
            /// The cut: coupler end C on rocker end C.
            loop C: revolute { parent: coupler, child: rocker, at: [0.2, 0.0], child_at: [0.2, 0.0] }
        }
    }

    /// The five-bar: two 2-link chains from (0, 0) and (0.1, 0), joined at the end effector.
    fn five_bar(right: TokenStream) -> TokenStream {
        quote! {
            struct FiveBar;
            link l1 { mass: 0.2, inertia: 3.75e-4, cog: [0.075, 0.0] }
            link l2 { mass: 0.2, inertia: 6.67e-4, cog: [0.1, 0.0] }
            link r1 { mass: 0.2, inertia: 3.75e-4, cog: [0.075, 0.0] }
            link r2 { mass: 0.2, inertia: 6.67e-4, cog: [0.1, 0.0] }
            joint left: revolute { parent: ground, child: l1, at: [0.0, 0.0], active }
            joint le: revolute { parent: l1, child: l2, at: [0.15, 0.0] }
            joint right: revolute { parent: ground, child: r1, at: [0.1, 0.0] #right }
            joint re: revolute { parent: r1, child: r2, at: [0.15, 0.0] }
            loop tip: revolute { parent: l2, child: r2, at: [0.2, 0.0], child_at: [0.2, 0.0] }
        }
    }

    #[test]
    fn four_bar_is_implicit_with_one_dof() {
        let mech = mechanism(four_bar(quote!()));
        assert_eq!(mech.closure, Closure::Implicit);
        assert_eq!(mech.dof, 1);
        assert_eq!(mech.independent, [2]);
        assert_eq!(mech.joints.len(), 3);
        assert!(mech.joints.iter().all(|j| j.follows.is_none()));
        assert_eq!(mech.topo, [0, 1, 2]);
        assert_eq!(mech.parent_joint, [0, 1, 2]);
        let [c] = &mech.loops[..] else {
            panic!("one loop expected: {:?}", mech.loops)
        };
        assert_eq!(c.name, "C");
        assert_eq!(c.kind, JointKind::Revolute);
        assert_eq!(c.parent, Some(1));
        assert_eq!(c.child, 2);
        assert_eq!(c.at, lit2(0.2, 0.0));
        assert_eq!(c.child_at, lit2(0.2, 0.0));
        assert_eq!(c.angle, Scalar::Lit(0.0));
    }

    #[test]
    fn redundant_four_bar_takes_the_first_active_joint() {
        let mech = mechanism(four_bar(quote!(, active)));
        assert_eq!(mech.closure, Closure::Implicit);
        assert_eq!(mech.dof, 1);
        assert_eq!(mech.independent, [0]);
        let active: Vec<bool> = mech.joints.iter().map(|j| j.active).collect();
        assert_eq!(active, [true, false, true]);
    }

    #[test]
    fn slider_crank() {
        let mech = mechanism(quote! {
            struct SliderCrank;
            link crank { mass: 0.5, inertia: 1e-4, cog: [0.025, 0.0] }
            link rod { mass: 1.0, inertia: 4e-3, cog: [0.1, 0.0] }
            link slider { mass: 2.0, inertia: 1e-3, cog: [0.0, 0.0] }
            joint crank: revolute { parent: ground, child: crank, active }
            joint rod: revolute { parent: crank, child: rod, at: [0.05, 0.0] }
            joint slide: prismatic { parent: ground, child: slider, axis: [1.0, 0.0] }
            loop B: revolute { parent: rod, child: slider, at: [0.2, 0.0] }
        });
        assert_eq!(mech.closure, Closure::Implicit);
        assert_eq!(mech.dof, 1);
        assert_eq!(mech.independent, [0]);
        assert_eq!(
            mech.joints[2].kind,
            JointKind::Prismatic {
                axis: lit2(1.0, 0.0)
            }
        );
        let b = &mech.loops[0];
        assert_eq!((b.parent, b.child), (Some(1), 2));
        assert_eq!(b.child_at, zero2());
    }

    #[test]
    fn prismatic_loop_joint() {
        // The slider-crank cut at the slide instead: the slider hangs from the rod.
        let mech = mechanism(quote! {
            struct SliderCrank;
            link crank { mass: 0.5, inertia: 1e-4, cog: [0.025, 0.0] }
            link rod { mass: 1.0, inertia: 4e-3, cog: [0.1, 0.0] }
            link slider { mass: 2.0, inertia: 1e-3, cog: [0.0, 0.0] }
            joint crank: revolute { parent: ground, child: crank, active }
            joint rod: revolute { parent: crank, child: rod, at: [0.05, 0.0] }
            joint pin: revolute { parent: rod, child: slider, at: [0.2, 0.0] }
            loop S: prismatic { parent: ground, child: slider, axis: [2, 0], angle: 0 }
        });
        assert_eq!(mech.dof, 1);
        assert_eq!(
            mech.loops[0].kind,
            JointKind::Prismatic {
                axis: lit2(1.0, 0.0)
            }
        );
        assert_eq!(mech.loops[0].parent, None);
    }

    #[test]
    fn five_bar_has_two_dof() {
        let mech = mechanism(five_bar(quote!(, active)));
        assert_eq!(mech.closure, Closure::Implicit);
        assert_eq!(mech.dof, 2);
        assert_eq!(mech.independent, [0, 2]);
        assert_eq!((mech.loops[0].parent, mech.loops[0].child), (Some(1), 3));
    }

    #[test]
    fn explicit_parallelogram() {
        let mech = mechanism(quote! {
            struct Parallelogram;
            link crank { mass: 0.628, inertia: 2.11e-3, cog: [0.1, 0.0] }
            link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.1, 0.0] }
            link rocker { mass: 0.628, inertia: 2.11e-3, cog: [0.1, 0.0] }
            // The crank stays parallel to the rocker, the coupler to the ground.
            joint A: revolute { parent: ground, child: crank, follows: D }
            joint B: revolute { parent: crank, child: coupler, at: [0.2, 0.0], follows: -D }
            joint D: revolute { parent: ground, child: rocker, at: [0.2, 0.0], active }
            loop C: revolute { parent: coupler, child: rocker, at: [0.2, 0.0], child_at: [0.2, 0.0] }
        });
        assert_eq!(mech.closure, Closure::Explicit);
        assert_eq!(mech.dof, 1);
        assert_eq!(mech.independent, [2]);
        assert_eq!(mech.joints[0].follows, Some(Scalar::Coord(2)));
        assert_eq!(
            mech.joints[1].follows,
            Some(Scalar::Neg(Box::new(Scalar::Coord(2))))
        );
        assert_eq!(mech.joints[2].follows, None);
        assert_eq!(mech.loops.len(), 1);
    }

    #[test]
    fn explicit_coupling_without_loops() {
        // A joint coupled to another, like gears, with no loop.
        let mut tokens = two_link();
        tokens.extend(quote! {
            link link3 { mass: 1, inertia: 1, cog: [0, 0] }
            joint th3: revolute { parent: link2, child: link3, follows: 0.5 * th1 }
        });
        let mech = mechanism(tokens);
        assert_eq!(mech.closure, Closure::Explicit);
        assert_eq!((mech.dof, &mech.independent[..]), (2, &[0, 1][..]));
    }

    #[test]
    fn watt_six_bar_has_two_loops() {
        // Two four-bars in series sharing the ternary rocker; the ground is ternary too.
        let mech = mechanism(quote! {
            struct Watt;
            link crank { mass: 1, inertia: 0.01, cog: [0.05, 0.0] }
            link coupler { mass: 1, inertia: 0.01, cog: [0.1, 0.0] }
            link rocker { mass: 1, inertia: 0.01, cog: [0.1, 0.0] }
            link coupler2 { mass: 1, inertia: 0.01, cog: [0.1, 0.0] }
            link rocker2 { mass: 1, inertia: 0.01, cog: [0.1, 0.0] }
            joint A: revolute { parent: ground, child: crank, active }
            joint B: revolute { parent: crank, child: coupler, at: [0.1, 0.0] }
            joint D: revolute { parent: ground, child: rocker, at: [0.2, 0.0] }
            joint E: revolute { parent: rocker, child: coupler2, at: [0.1, 0.1] }
            joint F: revolute { parent: ground, child: rocker2, at: [0.4, 0.0] }
            loop C: revolute { parent: coupler, child: rocker, at: [0.2, 0.0], child_at: [0.2, 0.0] }
            loop G: revolute { parent: coupler2, child: rocker2, at: [0.2, 0.0], child_at: [0.2, 0.0] }
        });
        assert_eq!(mech.closure, Closure::Implicit);
        assert_eq!(mech.dof, 1);
        assert_eq!(mech.independent, [0]);
        let names: Vec<&str> = mech.loops.iter().map(|l| l.name.as_str()).collect();
        assert_eq!(names, ["C", "G"]);
        assert_eq!((mech.loops[1].parent, mech.loops[1].child), (Some(3), 4));
    }

    #[test]
    fn functions_in_values() {
        let mech = mechanism(quote! {
            struct S;
            param l = 0.2;
            link a { mass: sqrt(4), inertia: 1, cog: [cos(PI), 0] }
            link b { mass: 1, inertia: 1, cog: [0, 0] }
            joint ja: revolute { parent: ground, child: a, angle: atan2(1, -l), active }
            joint jb: revolute { parent: a, child: b, follows: sin(ja) / l }
        });
        let call = |f, args| Scalar::Call(f, args);
        assert_eq!(mech.links[0].mass, call(Func::Sqrt, vec![Scalar::Lit(4.0)]));
        assert_eq!(
            mech.joints[0].angle,
            call(
                Func::Atan2,
                vec![Scalar::Lit(1.0), Scalar::Neg(Box::new(Scalar::Param(0)))]
            )
        );
        assert_eq!(
            mech.joints[1].follows,
            Some(Scalar::Div(
                Box::new(call(Func::Sin, vec![Scalar::Coord(0)])),
                Box::new(Scalar::Param(0))
            ))
        );
        // Functions are evaluated in checks too: `sqrt(-1)` is not finite.
        let errs = errors(quote! {
            struct S;
            link a { mass: 1, inertia: sqrt(-1), cog: [0, 0] }
            joint ja: revolute { parent: ground, child: a }
        });
        assert_eq!(errs, ["value is not finite: it is NaN"]);
    }

    #[test]
    fn function_errors() {
        let errs = errors(quote! {
            struct S;
            param p = sin(1, 2);
            link a { mass: atan2(1), inertia: sine(1), cog: [f64::cos(0), exp(1)] }
            joint ja: revolute { parent: ground, child: a, angle: (sin)(x) }
        });
        assert_eq!(
            errs,
            [
                "`sin` takes 1 argument, `sin(x)`, found 2".to_owned(),
                "`atan2` takes 2 arguments, `atan2(y, x)`, found 1".to_owned(),
                "unknown function `sine`; did you mean `sin`?".to_owned(),
                "write `cos` without a path".to_owned(),
                "unknown function `exp`; the functions are sin, cos, sqrt and atan2".to_owned(),
                format!("unsupported function; {VALUE_HELP}"),
            ]
        );
    }

    #[test]
    fn loop_errors() {
        let errs = errors(quote! {
            struct S;
            link crank { mass: 1, inertia: 1, cog: [0, 0] }
            link coupler { mass: 1, inertia: 1, cog: [0, 0] }
            link rocker { mass: 1, inertia: 1, cog: [0, 0] }
            joint A: revolute { parent: ground, child: crank, active }
            joint B: revolute { parent: crank, child: coupler, at: [0.2, 0] }
            joint D: revolute { parent: ground, child: rocker, at: [0.2, 0], active }
            loop C: revolute { parent: coupler, child: rocker, child_at: [0.2, 0], active }
            loop E: revolute { parent: cupler, child: rocker, follows: D }
            loop F: revolute { parent: rocker, child: ground }
            loop G: revolute { parent: rocker, child: rocker, at: [0.1, 0] }
            loop H: revolve { parent: ground, child: crank, axis: [1, 0], child_a: [0, 0] }
        });
        assert_eq!(
            errs,
            [
                "a loop-closing joint cannot be actuated; cut the loop at a passive joint instead",
                "unknown link `cupler`; did you mean `coupler`?",
                "a loop-closing joint has no coordinate to follow; give `follows` to the \
                 passive tree joints of the loop instead",
                "`ground` cannot be the child of a loop joint; make it the `parent` (and swap \
                 `at` and `child_at`)",
                "loop `G` attaches link `rocker` to itself; a loop-closing joint connects two \
                 different links, or a link and `ground`",
                "unknown loop joint kind `revolve`; expected `revolute` or `prismatic`",
                "unknown loop field `child_a`; expected one of: parent, child, at, child_at, \
                 angle, axis",
                "the loops leave the mechanism immobile: 3 joint coordinates − 2 × 5 loop \
                 constraints = −7 degrees of freedom",
            ]
        );
    }

    #[test]
    fn loops_share_the_joint_namespace() {
        let mut tokens = four_bar(quote!());
        tokens.extend(quote! {
            loop B: revolute { parent: coupler, child: rocker }
            joint C: revolute { parent: ground, child: coupler }
        });
        assert_eq!(
            errors(tokens),
            [
                "duplicate loop `B`: `joint B` is already declared above (joints and loop \
                 joints share one namespace)",
                "duplicate joint `C`: `loop C` is already declared above (joints and loop \
                 joints share one namespace)",
                // No mobility error: the counts are off by the duplicates.
            ]
        );
    }

    #[test]
    fn immobile_loops() {
        // A second loop on the four-bar: 3 − 2·2 = −1.
        let mut tokens = four_bar(quote!());
        tokens.extend(quote! {
            loop E: revolute { parent: crank, child: rocker, at: [0.1, 0], child_at: [0.1, 0] }
        });
        assert_eq!(
            errors(tokens),
            [
                "the loops leave the mechanism immobile: 3 joint coordinates − 2 × 2 loop \
              constraints = −1 degrees of freedom"
            ]
        );
        // A triangle: 2 − 2·1 = 0.
        let errs = errors(quote! {
            struct Triangle;
            link a { mass: 1, inertia: 1, cog: [0, 0] }
            link b { mass: 1, inertia: 1, cog: [0, 0] }
            joint ja: revolute { parent: ground, child: a, active }
            joint jb: revolute { parent: a, child: b, at: [1, 0] }
            loop c: revolute { parent: ground, child: b, at: [1, 0], child_at: [1, 0] }
        });
        assert_eq!(
            errs,
            [
                "the loops leave the mechanism immobile: 2 joint coordinates − 2 × 1 loop \
              constraints = 0 degrees of freedom"
            ]
        );
    }

    #[test]
    fn too_few_actuators() {
        assert_eq!(
            errors(five_bar(quote!())),
            [
                "the mechanism has 2 degrees of freedom but only 1 actuated joint; mark more \
              joints `active`, or choose its coordinates with `independent` (for a passive or \
              underactuated mechanism)"
            ]
        );
        let errs = errors(quote! {
            struct FourBar;
            link crank { mass: 1, inertia: 1, cog: [0, 0] }
            link coupler { mass: 1, inertia: 1, cog: [0, 0] }
            link rocker { mass: 1, inertia: 1, cog: [0, 0] }
            joint A: revolute { parent: ground, child: crank }
            joint B: revolute { parent: crank, child: coupler, at: [0.2, 0] }
            joint D: revolute { parent: ground, child: rocker, at: [0.2, 0] }
            loop C: revolute { parent: coupler, child: rocker, at: [0.2, 0], child_at: [0.2, 0] }
        });
        assert_eq!(
            errs,
            [
                "the mechanism has 1 degree of freedom but no actuated joint; mark more joints \
              `active`, or choose its coordinates with `independent` (for a passive or \
              underactuated mechanism)"
            ]
        );
    }

    #[test]
    fn loop_across_a_single_tree_joint() {
        let mut tokens = two_link();
        tokens.extend(quote! {
            loop x: revolute { parent: link1, child: link2, at: [0.05, 0.0] }
            loop y: revolute { parent: ground, child: link2, at: [0.2, 0.0] }
        });
        // `y` spans th1 and th2, which is fine (and leaves 2 − 4 dof, reported).
        assert_eq!(
            errors(tokens),
            [
                "loop `x` closes a cycle through the single tree joint `th2`: it would lock or \
                 duplicate that joint; a loop joint connects links at least two tree joints \
                 apart",
                "the loops leave the mechanism immobile: 2 joint coordinates − 2 × 2 loop \
                 constraints = −2 degrees of freedom",
            ]
        );
    }

    #[test]
    fn a_loop_does_not_connect_a_link() {
        let errs = errors(quote! {
            struct S;
            link a { mass: 1, inertia: 1, cog: [0, 0] }
            link b { mass: 1, inertia: 1, cog: [0, 0] }
            joint ja: revolute { parent: ground, child: a, active }
            loop lb: revolute { parent: a, child: b }
        });
        assert_eq!(
            errs,
            [
                "link `b` is not connected: no joint has it as child; a `loop` constrains \
                 links already in the tree, so it also needs a tree `joint`",
                "the loops leave the mechanism immobile: 1 joint coordinate − 2 × 1 loop \
                 constraints = −1 degrees of freedom",
            ]
        );
    }

    #[test]
    fn follows_errors() {
        let errs = errors(quote! {
            struct S;
            param D = 1;
            param q = 2;
            link a { mass: 1, inertia: 1, cog: [0, 0] }
            link b { mass: 1, inertia: 1, cog: [0, 0] }
            link c { mass: 1, inertia: 1, cog: [0, 0] }
            link d { mass: 1, inertia: 1, cog: [0, 0] }
            joint A: revolute { parent: ground, child: a, active }
            joint B: revolute { parent: a, child: b, follows: 2 * A, active }
            joint C: revolute { parent: b, child: c, follows: B + C + Q }
            joint D: revolute { parent: c, child: d, follows: D + L + Aa }
            loop L: revolute { parent: ground, child: d }
            loop M: revolute { parent: ground, child: c }
        });
        assert_eq!(
            errs,
            [
                "a joint with `follows` is passive and cannot be `active`; actuate a joint that \
                 its formula uses instead",
                "joint `B` is itself given by `follows`; a formula may only use independent \
                 coordinates (joints without `follows`)",
                "a `follows` formula cannot use its own joint's coordinate `C`; write it in \
                 terms of independent joints",
                "unknown name `Q`; a `follows` formula may use: A, D, q",
                "`D` is both a parameter and a joint; rename one of them to use it in `follows`",
                "`L` is a loop-closing joint, which has no coordinate; a `follows` formula uses \
                 tree joints",
                "unknown name `Aa`; did you mean `A`?",
                "explicit closure needs one `follows` per constrained direction: 2 per loop \
                 joint, found 3 for 2 loops",
            ]
        );
    }

    #[test]
    fn coordinates_only_in_follows() {
        let errs = errors(quote! {
            struct S;
            param p = A;
            link a { mass: 1, inertia: 1, cog: [A, 0] }
            link b { mass: 1, inertia: 1, cog: [0, 0] }
            joint A: revolute { parent: ground, child: a }
            joint B: revolute { parent: a, child: b, angle: sin(A), at: [L, 0] }
            loop L: revolute { parent: ground, child: b }
        });
        let coord = "joint coordinates are only allowed in `follows`; `A` is a joint, not a \
                     parameter";
        assert_eq!(
            errs,
            // `at` is checked before `angle`.
            [
                coord,
                coord,
                "`L` is a loop-closing joint, which has no coordinate",
                coord,
                "the loops leave the mechanism immobile: 2 joint coordinates − 2 × 1 loop \
                 constraints = 0 degrees of freedom",
            ]
        );
    }

    #[test]
    fn every_joint_following_is_immobile() {
        let errs = errors(quote! {
            struct S;
            link a { mass: 1, inertia: 1, cog: [0, 0] }
            joint A: revolute { parent: ground, child: a, follows: PI / 2 }
        });
        assert_eq!(
            errs,
            [
                "every joint has `follows`, so the mechanism has no independent coordinate; \
              remove `follows` from at least one joint"
            ]
        );
    }

    #[test]
    fn malformed_joints_do_not_cascade_into_loops() {
        // The malformed `D` may be the rocker's parent and the independent joint of `A`'s
        // formula; the malformed loop leaves the loop count unknown: no mobility errors.
        let errs = errors(quote! {
            struct S;
            link crank { mass: 1, inertia: 1, cog: [0, 0] }
            link coupler { mass: 1, inertia: 1, cog: [0, 0] }
            link rocker { mass: 1, inertia: 1, cog: [0, 0] }
            joint A: revolute { parent: ground, child: crank, follows: D }
            joint B: revolute { parent: crank, child: coupler, at: [0.2, 0] }
            joint D revolute { parent: ground, child: rocker, at: [0.2, 0] }
            loop C revolute { parent: coupler, child: rocker }
        });
        assert_eq!(errs, ["expected `:`", "expected `:`"]);
        // A follows count that a syntax error may have changed is not checked either.
        let tokens = four_bar(quote!(, follows = D));
        assert_eq!(errors(tokens), ["expected `:` after field name `follows`"]);
    }

    #[test]
    fn edit_distances() {
        assert_eq!(edit_distance("link1", "link1"), 0);
        assert_eq!(edit_distance("lnk1", "link1"), 1);
        assert_eq!(edit_distance("lnik1", "link1"), 2);
        assert_eq!(edit_distance("", "abc"), 3);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        let names = || ["upper".to_owned(), "lower".to_owned()].into_iter();
        assert_eq!(closest("uper", names()), Some("upper".to_owned()));
        assert_eq!(closest("x", names()), None);
    }
}
