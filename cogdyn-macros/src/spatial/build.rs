//! From the parsed input to a resolved [`Mechanism`]: names, values, the URDF file, locking,
//! merging. Every mistake is a `syn::Error` on the offending token (URDF problems point at the
//! path literal and name the file's line); all are reported together where possible.

use std::collections::HashMap;

use proc_macro2::Span;
use quote::ToTokens;
use syn::spanned::Spanned;
use syn::{Expr, Lit};

use crate::frontend::values::{Converter, VALUE_HELP};
use crate::frontend::{Ctxt, suggest};

use super::model::{
    self, Inertial, JointKind, Mechanism, Origin, Param, Placement, RawFrame, RawJoint, RawKind,
    RawLink, RawLoop, Tree, Use, Value,
};
use super::parse::{Entry, Input, Item, Name};
use super::urdf;

struct Cx {
    ctxt: Ctxt,
    params: Vec<Param>,
    /// Some item had a syntax error: names it may have declared are not reported unknown.
    recovering: bool,
}

impl Cx {
    fn error(&mut self, span: Span, msg: impl std::fmt::Display) {
        self.ctxt.error_at(span, msg);
    }

    fn error_on(&mut self, tokens: &impl ToTokens, msg: impl std::fmt::Display) {
        self.ctxt.error_spanned_by(tokens, msg);
    }

    /// The link named by `value` (`None` inside: the ground, where `ground_ok`); a missing
    /// value is reported with `missing()`'s span and message, an unknown name with a
    /// suggestion.
    fn link_ref(
        &mut self,
        tree: &Tree,
        value: Option<&Expr>,
        ground_ok: bool,
        missing: impl FnOnce() -> (Span, String),
    ) -> Option<Option<usize>> {
        let Some(value) = value else {
            let (span, msg) = missing();
            self.error(span, msg);
            return None;
        };
        let nm = self.string(value)?;
        if nm.text == "ground" && ground_ok {
            return Some(None);
        }
        match find(tree, &nm.text) {
            Some(l) => Some(Some(l)),
            None => {
                let known = link_names(tree);
                self.unknown(nm.span, "link", &nm.text, &known);
                None
            }
        }
    }

    /// `unknown {what} `{name}``, with a suggestion among `known`; silent while recovering
    /// from a syntax error (the broken item may be the one that declares it).
    fn unknown(&mut self, span: Span, what: &str, name: &str, known: &[String]) {
        if !self.recovering {
            self.ctxt
                .error_at(span, suggest::unknown(what, name, known));
        } else if self.ok() {
            // Never succeed without an error: the syntax errors are recorded already.
            self.ctxt.error_at(span, format!("unknown {what} `{name}`"));
        }
    }

    fn ok(&self) -> bool {
        self.ctxt.error_count() == 0
    }

    /// Every error recorded so far, combined (the caller returns it).
    fn fail(self) -> syn::Error {
        match self.ctxt.check() {
            Err(e) => e,
            Ok(()) => syn::Error::new(Span::call_site(), "the definition is invalid"),
        }
    }

    /// A scalar in the value language both front ends share ([`Converter`]): numbers, `PI`,
    /// parameters, `+ − * /`, parentheses, `sin`, `cos`, `sqrt`, `atan2`; finite with the
    /// parameter defaults.
    fn value(&mut self, e: &Expr) -> Option<Value> {
        let params = &self.params;
        let ctxt = &self.ctxt;
        let names = |path: &syn::ExprPath| -> Option<Value> {
            let Some(ident) = path.path.get_ident().filter(|_| path.qself.is_none()) else {
                ctxt.error_spanned_by(path, format!("paths are not supported; {VALUE_HELP}"));
                return None;
            };
            if ident == "PI" {
                return Some(Value::Lit(std::f64::consts::PI));
            }
            let name = crate::frontend::naming::name(ident);
            match params.iter().position(|q| q.name == name) {
                Some(i) => Some(Value::Param(i)),
                None => {
                    let known: Vec<String> = params.iter().map(|p| p.name.clone()).collect();
                    ctxt.error_spanned_by(ident, suggest::unknown("parameter", &name, &known));
                    None
                }
            }
        };
        let v = Converter {
            cx: ctxt,
            names: &names,
        }
        .scalar(e)?;
        // A parameter whose default is broken (NaN, reported at the parameter) evaluates to
        // `None`: no second error here.
        let x = v.eval_with(
            &|i| Some(params[i].default).filter(|d| d.is_finite()),
            &|_| None,
        );
        if let Some(x) = x
            && !x.is_finite()
        {
            let with = if v.any_leaf(&|l| matches!(l, Value::Param(_))) {
                " with the parameter defaults"
            } else {
                ""
            };
            ctxt.error_spanned_by(e, format!("value is not finite: it is {x}{with}"));
            return None;
        }
        if let Some(fault) = v.fold_fault(params.len(), 0) {
            ctxt.error_spanned_by(e, format!("this value cannot be computed: {fault}"));
            return None;
        }
        Some(v)
    }

    /// A finite number (no parameters): placements and axes are fixed at compile time.
    fn number(&mut self, e: &Expr) -> Option<f64> {
        self.number_of(
            e,
            "placements and axes must be numbers (parameters are allowed in masses, inertias, COGs and gravity)",
        )
    }

    /// A finite number; `why` is the message when the value uses a parameter.
    fn number_of(&mut self, e: &Expr, why: &str) -> Option<f64> {
        let v = self.value(e)?;
        match v.number() {
            Some(x) if x.is_finite() => Some(x),
            Some(_) => {
                self.error_on(e, "this value is not finite");
                None
            }
            None => {
                self.error_on(e, why);
                None
            }
        }
    }

    fn values(&mut self, e: &Expr, lens: &[usize]) -> Option<Vec<Value>> {
        let Expr::Array(a) = e else {
            self.error_on(e, format!("expected `[…]` with {} values", show_lens(lens)));
            return None;
        };
        if !lens.contains(&a.elems.len()) {
            self.error_on(
                e,
                format!(
                    "expected {} values, found {}",
                    show_lens(lens),
                    a.elems.len()
                ),
            );
            return None;
        }
        let vals: Vec<Option<Value>> = a.elems.iter().map(|x| self.value(x)).collect();
        vals.into_iter().collect()
    }

    fn vec3(&mut self, e: &Expr) -> Option<[f64; 3]> {
        let Expr::Array(a) = e else {
            self.error_on(e, "expected `[x, y, z]`");
            return None;
        };
        if a.elems.len() != 3 {
            self.error_on(e, format!("expected 3 values, found {}", a.elems.len()));
            return None;
        }
        let v: Vec<Option<f64>> = a.elems.iter().map(|x| self.number(x)).collect();
        let v: Vec<f64> = v.into_iter().collect::<Option<_>>()?;
        Some([v[0], v[1], v[2]])
    }

    fn names(&mut self, e: &Expr) -> Option<Vec<Name>> {
        let Expr::Array(a) = e else {
            self.error_on(e, "expected a list `[name, …]`");
            return None;
        };
        let mut out = Vec::new();
        for x in &a.elems {
            match x {
                Expr::Lit(l) if matches!(l.lit, Lit::Str(_)) => {
                    let Lit::Str(s) = &l.lit else { unreachable!() };
                    out.push(Name {
                        text: s.value(),
                        span: s.span(),
                    });
                }
                Expr::Path(p) if p.path.get_ident().is_some() => out.push(Name {
                    text: crate::frontend::naming::name(p.path.get_ident().expect("checked")),
                    span: p.span(),
                }),
                _ => self.error_on(x, "expected a name (an identifier or a string)"),
            }
        }
        Some(out)
    }

    /// `floating` (true) or `fixed` (false), the value of `base:`.
    fn base_kind(&mut self, e: &Expr) -> Option<bool> {
        if let Expr::Path(p) = e
            && let Some(id) = p.path.get_ident()
        {
            match id.to_string().as_str() {
                "floating" => return Some(true),
                "fixed" => return Some(false),
                _ => {}
            }
        }
        self.error_on(
            e,
            "expected `floating` (the root link on a free-flyer joint) or `fixed` (the root link is the ground, the default)",
        );
        None
    }

    fn string(&mut self, e: &Expr) -> Option<Name> {
        match e {
            Expr::Lit(l) => match &l.lit {
                Lit::Str(s) => Some(Name {
                    text: s.value(),
                    span: s.span(),
                }),
                _ => {
                    self.error_on(e, "expected a string");
                    None
                }
            },
            Expr::Path(p) if p.path.get_ident().is_some() => Some(Name {
                text: crate::frontend::naming::name(p.path.get_ident().expect("checked")),
                span: p.span(),
            }),
            _ => {
                self.error_on(e, "expected a string");
                None
            }
        }
    }
}

fn show_lens(lens: &[usize]) -> String {
    lens.iter()
        .map(|l| l.to_string())
        .collect::<Vec<_>>()
        .join(" or ")
}

/// Settings that only a URDF import takes.
struct UrdfSettings<'a> {
    path: Option<(Name, &'a Expr)>,
    root: Option<Name>,
    /// `base: floating;`: the root link on a free-flyer joint to the ground.
    floating: bool,
    tips: Vec<Name>,
    actuated: Option<Vec<Name>>,
    /// `independent: […]`: the coordinates of the closed mechanism (loops only).
    independent: Option<Vec<Name>>,
    lock: Vec<(Name, f64)>,
    frames: Option<Vec<Name>>,
}

/// What the items other than links, joints, frames and loops say.
struct Settings<'a> {
    gravity_expr: Option<&'a Expr>,
    us: UrdfSettings<'a>,
    /// Number of `link`, `joint` and `frame` items.
    dsl_items: usize,
    /// Where each setting (and `spatial;`, `lock`) was given, for "given twice" and misplaced
    /// settings.
    seen: HashMap<String, Span>,
}

/// Pass 1: parameters (collected first, so that values may refer to them wherever they are
/// declared), gravity, the URDF settings and `spatial;`.
fn settings<'a>(cx: &mut Cx, input: &'a Input) -> Settings<'a> {
    let mut gravity_expr: Option<&Expr> = None;
    let mut us = UrdfSettings {
        path: None,
        root: None,
        floating: false,
        tips: Vec::new(),
        actuated: None,
        independent: None,
        lock: Vec::new(),
        frames: None,
    };
    let mut dsl_items = 0usize;
    let mut seen: HashMap<String, Span> = HashMap::new();
    for item in &input.items {
        match item {
            Item::Spatial { key } => {
                if seen.insert("spatial".into(), key.span()).is_some() {
                    cx.error(key.span(), "`spatial;` is given twice");
                }
            }
            Item::Param { attrs, name, value } => {
                let n = crate::frontend::naming::name(name);
                if cx.params.iter().any(|p| p.name == n) {
                    cx.error(name.span(), format!("parameter `{n}` is declared twice"));
                    continue;
                }
                if crate::frontend::naming::RESERVED_FIELDS.contains(&n.as_str()) || n == "PI" {
                    cx.error(
                        name.span(),
                        format!("`{n}` is a field or constant of every generated mechanism and cannot name a parameter"),
                    );
                    continue;
                }
                // A broken default is reported once; the parameter is still declared (with a
                // NaN default that silences the value checks using it), so its uses are not
                // "unknown parameter" too.
                let default = match cx.value(value).map(|v| v.number()) {
                    Some(Some(x)) => x,
                    Some(None) => {
                        cx.error_on(value, "a parameter's default must be a number");
                        f64::NAN
                    }
                    None => f64::NAN,
                };
                let docs = attrs
                    .iter()
                    .filter_map(|a| match &a.meta {
                        syn::Meta::NameValue(nv) if nv.path.is_ident("doc") => match &nv.value {
                            Expr::Lit(l) => match &l.lit {
                                Lit::Str(s) => Some(s.value()),
                                _ => None,
                            },
                            _ => None,
                        },
                        _ => None,
                    })
                    .collect();
                cx.params.push(Param {
                    name: n,
                    default,
                    docs,
                });
            }
            Item::Setting { key, value } => {
                let k = key.to_string();
                if seen.insert(k.clone(), key.span()).is_some() {
                    cx.error(key.span(), format!("`{k}` is given twice"));
                    continue;
                }
                match k.as_str() {
                    "gravity" => gravity_expr = Some(value),
                    "urdf" => us.path = cx.string(value).map(|n| (n, value)),
                    "root" => us.root = cx.string(value),
                    "base" => us.floating = cx.base_kind(value).unwrap_or(false),
                    "tip" => us.tips = cx.string(value).into_iter().collect(),
                    "tips" => us.tips = cx.names(value).unwrap_or_default(),
                    "actuated" => us.actuated = cx.names(value),
                    "independent" => us.independent = cx.names(value),
                    "frames" => us.frames = cx.names(value),
                    // The parser accepts only the keys above.
                    _ => {}
                }
            }
            Item::Lock { key, entries } => {
                if seen.insert("lock".into(), key.span()).is_some() {
                    cx.error(key.span(), "`lock` is given twice");
                }
                for (n, v) in entries {
                    if let Some(x) = cx.number_of(
                        v,
                        "a locked joint's value must be a number (it is fixed at compile time)",
                    ) {
                        us.lock.push((
                            Name {
                                text: n.text.clone(),
                                span: n.span,
                            },
                            x,
                        ));
                    }
                }
            }
            Item::Link { .. } | Item::Joint { .. } | Item::Frame { .. } => dsl_items += 1,
            Item::Loop { .. } => {}
        }
    }
    Settings {
        gravity_expr,
        us,
        dsl_items,
        seen,
    }
}

pub fn build(input: &Input) -> Result<Mechanism, syn::Error> {
    let mut cx = Cx {
        ctxt: Ctxt::new(),
        params: Vec::new(),
        recovering: !input.errors.is_empty(),
    };
    for e in &input.errors {
        cx.ctxt.syn_error(e.clone());
    }
    let options = crate::frontend::options::header_options(&cx.ctxt, &input.attrs);
    let Settings {
        gravity_expr,
        mut us,
        dsl_items,
        seen,
    } = settings(&mut cx, input);
    // Params are collected first so that values may refer to them wherever they are declared:
    // gravity and the DSL items are converted after this loop.
    let gravity: Option<[Value; 3]> = gravity_expr.and_then(|e| {
        cx.values(e, &[3])
            .map(|v| [v[0].clone(), v[1].clone(), v[2].clone()])
    });
    if let (Some(&spatial), Some(_)) = (seen.get("spatial"), seen.get("urdf")) {
        cx.error(
            spatial,
            "a URDF import is spatial already: remove `spatial;` (it starts a definition written in the spatial DSL)",
        );
    }
    let has_loops = input.items.iter().any(|i| matches!(i, Item::Loop { .. }));
    // Actuated and independent joints by name (they matter with loops only).
    let mut active_names: Vec<String> = Vec::new();
    let mut independent_names: Vec<Name> = Vec::new();
    let (tree, uses, provenance, source_file) = if let Some((path, path_expr)) = us.path.take() {
        for item in &input.items {
            match item {
                Item::Link { name, .. } | Item::Joint { name, .. } | Item::Frame { name, .. } => {
                    cx.error(
                        name.span(),
                        "`link`, `joint` and `frame` items cannot be mixed with `urdf:` (use `frames:` to name URDF links)",
                    );
                }
                _ => {}
            }
        }
        if has_loops && let Some(act) = &us.actuated {
            active_names = act.iter().map(|n| n.text.clone()).collect();
        }
        if let Some(ind) = us.independent.take() {
            independent_names = ind;
        }
        match from_urdf(&mut cx, &path, path_expr, &us, has_loops) {
            Some(x) => x,
            None => return Err(cx.fail()),
        }
    } else {
        for key in ["root", "base", "tip", "tips", "actuated", "frames", "lock"] {
            if let Some(&span) = seen.get(key) {
                cx.error(
                    span,
                    format!("`{key}` belongs to a URDF import (`urdf: \"…\";`)"),
                );
            }
        }
        if let Some(&span) = seen.get("independent") {
            cx.error(
                span,
                "`independent: […]` belongs to a URDF import; in the DSL, mark the joints themselves `independent`",
            );
        }
        // `urdf:` given but not a path is reported already.
        if dsl_items == 0 && !seen.contains_key("urdf") {
            cx.error(
                input.name.span(),
                "a spatial mechanism needs `link` and `joint` items, or `urdf: \"path\";`",
            );
            return Err(cx.fail());
        }
        let tree = from_dsl(&mut cx, input, &mut active_names, &mut independent_names);
        let uses = vec![Use::Coordinate; tree.joints.len()];
        (tree, uses, Vec::new(), None)
    };
    let raw_loops = loops_from(&mut cx, input, &tree);
    if options.runtime_inertia.is_some() {
        for link in &tree.links {
            let uses_param = link.inertial.as_ref().is_some_and(|i| {
                let p = &|v: &Value| matches!(v, Value::Param(_));
                i.mass.any_leaf(p)
                    || i.com.iter().any(|v| v.any_leaf(p))
                    || i.inertia.iter().flatten().any(|v| v.any_leaf(p))
            });
            if uses_param {
                cx.error(
                    link.origin.span,
                    format!(
                        "link `{}` has a `param` in its mass, cog or inertia, but with `inertial_parameters = runtime` every link's mass properties are the runtime field `inertial_parameters`; write numbers here (they become the field's defaults)",
                        link.name
                    ),
                );
            }
        }
    }
    if !cx.ok() {
        return Err(cx.fail());
    }
    let ((bodies, joints, frames, coordinates), places) =
        match model::resolve_with_links(&tree, &uses) {
            Ok(x) => x,
            Err(e) => {
                let msg = match (&source_file, e.origin.line) {
                    (Some(_), Some(line)) => {
                        format!("{}:{line}: {}", display_path(input), e.message)
                    }
                    _ => e.message,
                };
                return Err(syn::Error::new(e.origin.span, msg));
            }
        };
    if source_file.is_some() {
        check_moving_inertias(input, &tree, &bodies)?;
    }
    if joints.is_empty() {
        return Err(syn::Error::new(
            input.name.span(),
            "the mechanism has no moving joint (every joint is fixed or locked)",
        ));
    }
    check_frame_names(input, &frames)?;
    if let (Some(j), Some(b)) = (joints.first(), bodies.first())
        && j.kind == JointKind::Free
        && b.parts.is_empty()
        && joints.iter().filter(|c| c.parent == Some(0)).count() == 1
    {
        return Err(syn::Error::new(
            input.name.span(),
            format!(
                "the floating base `{}` has no mass and a single joint below it: that joint and the base can move the same way, so the mass matrix is singular; float the link below it (`root:`) or give the base mass",
                b.name
            ),
        ));
    }
    if let (Some(raw), Some(j)) = (raw_loops.first(), joints.first())
        && j.kind == JointKind::Free
    {
        return Err(syn::Error::new(
            raw.origin.span,
            "loops on a floating base are not supported yet: close the loop on a fixed-base mechanism",
        ));
    }
    if let (Some(raw), Some(j)) = (
        raw_loops.first(),
        joints.iter().find(|j| j.kind == JointKind::Spherical),
    ) {
        return Err(syn::Error::new(
            raw.origin.span,
            format!(
                "loops in a tree with spherical joints are not supported yet (joint `{}` is spherical): cut the loop at the ball joint (declare that joint as `loop NAME: spherical`), or build the tree's ball joints from revolute joints",
                j.name
            ),
        ));
    }
    let mut loops = Vec::new();
    for raw in &raw_loops {
        let Some(lp) = model::Loop::resolve(raw, &places) else {
            return Err(syn::Error::new(
                raw.origin.span,
                format!(
                    "loop `{}` joins a link that is not part of the kept tree",
                    raw.name
                ),
            ));
        };
        if lp.parent == lp.child {
            return Err(syn::Error::new(
                raw.origin.span,
                format!(
                    "loop `{}` joins two links that move as one body (fixed or locked to each other): it closes nothing",
                    raw.name
                ),
            ));
        }
        loops.push(lp);
    }
    let active = coordinates
        .iter()
        .map(|c| active_names.contains(c))
        .collect();
    let independent = independent_coordinates(&independent_names, &coordinates, !loops.is_empty())?;
    let default_gravity = if source_file.is_some() {
        [Value::Lit(0.0), Value::Lit(0.0), Value::Lit(-9.81)]
    } else {
        [Value::Lit(0.0), Value::Lit(0.0), Value::Lit(0.0)]
    };
    Ok(Mechanism {
        attrs: crate::frontend::options::forwarded(&input.attrs),
        max_statements: options.max_statements,
        derivatives: options.derivatives,
        runtime_inertia: options.runtime_inertia.is_some(),
        vis: input.vis.to_token_stream(),
        name: crate::frontend::naming::name(&input.name),
        name_span: input.name.span(),
        params: cx.params,
        gravity: gravity.unwrap_or(default_gravity),
        bodies,
        joints,
        frames,
        coordinates,
        source_file,
        provenance,
        loops,
        active,
        independent,
    })
}

/// The coordinates named `independent`: each must be a coordinate of the cut tree (not fixed,
/// locked or a mimic), named once, and only a mechanism with loops has a choice.
fn independent_coordinates(
    names: &[Name],
    coordinates: &[String],
    has_loops: bool,
) -> Result<Vec<(usize, Span)>, syn::Error> {
    if let (Some(n), false) = (names.first(), has_loops) {
        return Err(syn::Error::new(
            n.span,
            "`independent` chooses the coordinates of a closed loop; this mechanism has no loops, so every joint is a coordinate already",
        ));
    }
    let mut out: Vec<(usize, Span)> = Vec::new();
    for n in names {
        let Some(c) = coordinates.iter().position(|c| *c == n.text) else {
            let hint = suggest::hint(&n.text, coordinates);
            return Err(syn::Error::new(
                n.span,
                format!(
                    "`{}` is not a coordinate of the cut tree (unknown, fixed, locked or a mimic joint){hint}",
                    n.text
                ),
            ));
        };
        if out.iter().any(|&(k, _)| k == c) {
            return Err(syn::Error::new(
                n.span,
                format!("`{}` is named `independent` twice", n.text),
            ));
        }
        out.push((c, n.span));
    }
    Ok(out)
}

/// A moving body's inertia (its links merged) must be positive semi-definite, or `H` is not
/// a mass matrix. Checked on the merged bodies, not per URDF link: published files carry
/// impossible inertias on links that are fixed to the base (TIAGo's antennas), which no
/// joint moves and which therefore cannot matter.
fn check_moving_inertias(
    input: &Input,
    tree: &Tree,
    bodies: &[model::Body],
) -> Result<(), syn::Error> {
    for b in bodies {
        if let Some(p) = merged_moments(&b.parts) {
            let tol = 1e-6 * p[2].abs().max(p[0].abs()) + 1e-12;
            if p[0] < -tol {
                // At the path literal, with the line of the moved link (where its inertia is).
                let link = tree.links.iter().find(|l| l.name == b.name);
                let span = link.map_or(input.name.span(), |l| l.origin.span);
                let at = link
                    .and_then(|l| l.origin.line)
                    .map_or(String::new(), |line| format!(":{line}"));
                return Err(syn::Error::new(
                    span,
                    format!(
                        "{}{at}: the body moved with link `{}` has an inertia that is not positive semi-definite (principal moments {:.6e}, {:.6e}, {:.6e} about its COG): check the `<inertia>` of that link and of the links fixed to it",
                        display_path(input),
                        b.name,
                        p[0],
                        p[1],
                        p[2]
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Frame names become method names (`frame_jacobian_<name>`, other characters as `_`): no two
/// may give the same name.
fn check_frame_names(input: &Input, frames: &[model::Frame]) -> Result<(), syn::Error> {
    let mut idents: HashMap<String, &str> = HashMap::new();
    for f in frames {
        if let Some(other) = idents.insert(super::codegen::sanitize(&f.name), &f.name) {
            return Err(syn::Error::new(
                input.name.span(),
                format!(
                    "frames `{other}` and `{}` would both be named `{}` in method names: name only one of them",
                    f.name,
                    super::codegen::sanitize(&f.name)
                ),
            ));
        }
    }
    Ok(())
}

/// The path as the user wrote it (for messages).
fn display_path(input: &Input) -> String {
    for item in &input.items {
        if let Item::Setting { key, value } = item
            && key == "urdf"
            && let Expr::Lit(l) = value
            && let Lit::Str(s) = &l.lit
        {
            return s.value();
        }
    }
    String::new()
}

/// The URDF's root link: `root:` if given, else the one link that is nobody's child.
fn urdf_root(
    cx: &mut Cx,
    tree: &Tree,
    us: &UrdfSettings,
    path: &Name,
    span: Span,
) -> Option<usize> {
    let is_child: Vec<bool> = (0..tree.links.len())
        .map(|l| tree.joints.iter().any(|j| j.child == l))
        .collect();
    let root = match &us.root {
        Some(r) => match find(tree, &r.text) {
            Some(i) => i,
            None => {
                let hint = suggest::hint(&r.text, &link_names(tree));
                cx.error(
                    r.span,
                    format!("`{}` has no link `{}`{hint}", path.text, r.text),
                );
                return None;
            }
        },
        None => {
            let roots: Vec<usize> = (0..tree.links.len()).filter(|&l| !is_child[l]).collect();
            match roots.as_slice() {
                [r] => *r,
                [] => {
                    cx.error(span, format!("`{}` has no root link", path.text));
                    return None;
                }
                many => {
                    let names: Vec<&str> =
                        many.iter().map(|&l| tree.links[l].name.as_str()).collect();
                    cx.error(
                        span,
                        format!(
                            "`{}` has several root links ({}): choose one with `root: \"…\";`",
                            path.text,
                            names.join(", ")
                        ),
                    );
                    return None;
                }
            }
        }
    };
    Some(root)
}

/// Links kept: the root's subtree, or only the paths root → tips.
fn urdf_kept(cx: &mut Cx, tree: &Tree, us: &UrdfSettings, path: &Name, root: usize) -> Vec<bool> {
    let parent_joint = |tree: &Tree, l: usize| tree.joints.iter().position(|j| j.child == l);
    let n_links = tree.links.len();
    let descends = |tree: &Tree, mut l: usize| -> bool {
        loop {
            if l == root {
                return true;
            }
            match parent_joint(tree, l) {
                Some(j) => l = tree.joints[j].parent.expect("file joints have parents"),
                None => return false,
            }
        }
    };
    let mut keep: Vec<bool> = (0..n_links).map(|l| descends(tree, l)).collect();
    if !us.tips.is_empty() {
        let mut on_path = vec![false; n_links];
        for t in &us.tips {
            let Some(mut l) = find(tree, &t.text) else {
                let hint = suggest::hint(&t.text, &link_names(tree));
                cx.error(
                    t.span,
                    format!("`{}` has no link `{}`{hint}", path.text, t.text),
                );
                continue;
            };
            if !keep[l] {
                cx.error(
                    t.span,
                    format!("link `{}` is not below the root link", t.text),
                );
                continue;
            }
            loop {
                on_path[l] = true;
                if l == root {
                    break;
                }
                let j = parent_joint(tree, l).expect("below the root");
                l = tree.joints[j].parent.expect("file joints have parents");
            }
        }
        // A floating base is a body: the links fixed to it (off every path to a tip) are part
        // of its mass, not ground to drop.
        if us.floating {
            let mut changed = true;
            while changed {
                changed = false;
                for j in &tree.joints {
                    if let Some(p) = j.parent
                        && j.kind == RawKind::Fixed
                        && p < n_links
                        && on_path[p]
                        && keep[j.child]
                        && !on_path[j.child]
                        && is_fixed_to_root(tree, p, root)
                    {
                        on_path[j.child] = true;
                        changed = true;
                    }
                }
            }
        }
        keep = on_path;
    }
    keep
}

/// Whether link `l` is joined to `root` by fixed joints only.
fn is_fixed_to_root(tree: &Tree, mut l: usize, root: usize) -> bool {
    loop {
        if l == root {
            return true;
        }
        match tree.joints.iter().find(|j| j.child == l) {
            Some(j) if j.kind == RawKind::Fixed => match j.parent {
                Some(p) => l = p,
                None => return false,
            },
            _ => return false,
        }
    }
}

/// Which joints are coordinates, locked (`lock:`) or, with `actuated:`, left out; the locked
/// values by joint.
fn urdf_uses(
    cx: &mut Cx,
    tree: &Tree,
    us: &UrdfSettings,
    path: &Name,
    mimic: &[Option<urdf::Mimic>],
    kept_file_index: &[usize],
    has_loops: bool,
) -> (Vec<Use>, HashMap<usize, f64>) {
    // The free-flyer (`base: floating;`) is not a file joint: it cannot be locked or chosen.
    let find_joint = |tree: &Tree, n: &str| {
        (tree.joints.iter()).position(|j| j.name == n && j.kind != RawKind::Moving(JointKind::Free))
    };
    let mut uses = vec![Use::Coordinate; tree.joints.len()];
    let mut lock_value: HashMap<usize, f64> = HashMap::new();
    for (n, v) in &us.lock {
        match find_joint(tree, &n.text) {
            Some(j) if matches!(tree.joints[j].kind, RawKind::Moving(_)) => {
                lock_value.insert(j, *v);
            }
            Some(_) => cx.error(
                n.span,
                format!("joint `{}` is fixed: nothing to lock", n.text),
            ),
            None => {
                let hint = suggest::hint(&n.text, &joint_names(tree));
                cx.error(
                    n.span,
                    format!(
                        "the kept tree of `{}` has no joint `{}`{hint}",
                        path.text, n.text
                    ),
                )
            }
        }
    }
    let mut chosen = vec![false; tree.joints.len()];
    if let Some(act) = &us.actuated {
        for n in act {
            match find_joint(tree, &n.text) {
                Some(j) if matches!(tree.joints[j].kind, RawKind::Moving(_)) => {
                    if lock_value.contains_key(&j) {
                        cx.error(
                            n.span,
                            format!("joint `{}` is both actuated and locked", n.text),
                        );
                    }
                    let fi = kept_file_index[j];
                    if let Some(mm) = mimic.get(fi).and_then(Option::as_ref) {
                        cx.error(
                            n.span,
                            format!(
                                "joint `{}` mimics `{}` and follows it: it cannot be actuated on its own",
                                n.text, mm.joint
                            ),
                        );
                    }
                    chosen[j] = true;
                }
                Some(_) => cx.error(n.span, format!("joint `{}` is fixed", n.text)),
                None => {
                    let hint = suggest::hint(&n.text, &joint_names(tree));
                    cx.error(
                        n.span,
                        format!(
                            "the kept tree of `{}` has no joint `{}`{hint}",
                            path.text, n.text
                        ),
                    )
                }
            }
        }
        // With loops, `actuated` names the actuators; the other joints stay passive coordinates
        // of the cut tree (lock them with `lock`).
        for (j, u) in uses.iter_mut().enumerate() {
            let passive = has_loops && !lock_value.contains_key(&j);
            let free = tree.joints[j].kind == RawKind::Moving(JointKind::Free);
            if !chosen[j] && !passive && !free {
                *u = Use::Locked(lock_value.get(&j).copied().unwrap_or(0.0));
            }
        }
    } else {
        for (&j, &v) in &lock_value {
            uses[j] = Use::Locked(v);
        }
    }
    (uses, lock_value)
}

/// Mimic joints follow their master, `θ = multiplier·θ_master + offset` (URDF), unless locked
/// explicitly; a mimic of a locked joint is locked at the corresponding value.
#[allow(clippy::too_many_arguments)]
fn apply_mimics(
    cx: &mut Cx,
    tree: &Tree,
    path: &Name,
    span: Span,
    mimic: &[Option<urdf::Mimic>],
    kept_file_index: &[usize],
    lock_value: &HashMap<usize, f64>,
    uses: &mut [Use],
) {
    // The free-flyer (`base: floating;`) is not a file joint: it cannot be locked or chosen.
    let find_joint = |tree: &Tree, n: &str| {
        (tree.joints.iter()).position(|j| j.name == n && j.kind != RawKind::Moving(JointKind::Free))
    };
    let masters = uses.to_vec();
    for j in 0..tree.joints.len() {
        let fi = kept_file_index[j];
        if fi == usize::MAX || lock_value.contains_key(&j) {
            continue;
        }
        let Some(mm) = &mimic[fi] else { continue };
        let master = find_joint(tree, &mm.joint)
            .filter(|&k| matches!(tree.joints[k].kind, RawKind::Moving(_)));
        let is_mimic = |k: usize| mimic.get(kept_file_index[k]).is_some_and(Option::is_some);
        match master.map(|k| (k, masters[k])) {
            Some((k, Use::Coordinate)) if !is_mimic(k) => {
                uses[j] = Use::Mimic {
                    master: k,
                    multiplier: mm.multiplier,
                    offset: mm.offset,
                }
            }
            Some((k, Use::Locked(v))) if !is_mimic(k) => {
                uses[j] = Use::Locked(mm.multiplier * v + mm.offset)
            }
            Some(_) => file_error(
                cx,
                path,
                span,
                mm.line,
                &format!(
                    "joint `{}` mimics `{}`, which is itself a mimic joint (not supported): lock one of them",
                    tree.joints[j].name, mm.joint
                ),
            ),
            None => file_error(
                cx,
                path,
                span,
                mm.line,
                &format!(
                    "joint `{}` mimics `{}`, which is not a movable joint of the kept tree",
                    tree.joints[j].name, mm.joint
                ),
            ),
        }
    }
}

/// An error of the URDF file at `line`, on the path literal.
fn file_error(cx: &mut Cx, path: &Name, span: Span, line: usize, msg: &str) {
    cx.error(span, format!("{}:{line}: {msg}", path.text));
}

type Built = (Tree, Vec<Use>, Vec<String>, Option<String>);

/// The name of the free-flyer joint of `base: floating;` (Pinocchio's `root_joint`), shown in
/// the docs' joint table and `BODY_JOINTS`; it cannot be locked, actuated or mimicked.
pub const FLOATING_BASE: &str = "root_joint";

fn from_urdf(
    cx: &mut Cx,
    path: &Name,
    path_expr: &Expr,
    us: &UrdfSettings,
    has_loops: bool,
) -> Option<Built> {
    let span = path_expr.span();
    let dir = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".to_string());
    let full = std::path::Path::new(&dir).join(&path.text);
    let text = match std::fs::read_to_string(&full) {
        Ok(t) => t,
        Err(e) => {
            cx.error(
                span,
                format!(
                    "cannot read URDF `{}` (relative to the crate's manifest directory): {e}",
                    path.text
                ),
            );
            return None;
        }
    };
    let file_err = |cx: &mut Cx, line: usize, msg: &str| {
        cx.error(span, format!("{}:{line}: {msg}", path.text));
    };
    let u = match urdf::read(&text, span) {
        Ok(u) => u,
        Err(e) => {
            file_err(cx, e.line, &e.message);
            return None;
        }
    };
    let mut tree = u.tree;
    let root = urdf_root(cx, &tree, us, path, span)?;
    let keep = urdf_kept(cx, &tree, us, path, root);
    // Joints of the kept tree, with the root attached to the ground.
    let file_joints = std::mem::take(&mut tree.joints);
    let mut kept_file_index = Vec::new();
    for (k, j) in file_joints.into_iter().enumerate() {
        if keep[j.child] && j.parent.is_some_and(|p| keep[p]) {
            tree.joints.push(j);
            kept_file_index.push(k);
        }
    }
    tree.joints.insert(
        0,
        RawJoint {
            name: if us.floating {
                FLOATING_BASE.to_string()
            } else {
                "<ground>".to_string()
            },
            kind: if us.floating {
                RawKind::Moving(JointKind::Free)
            } else {
                RawKind::Fixed
            },
            parent: None,
            child: root,
            placement: Placement::IDENTITY,
            axis: [1.0, 0.0, 0.0],
        },
    );
    kept_file_index.insert(0, usize::MAX);
    let (mut uses, lock_value) =
        urdf_uses(cx, &tree, us, path, &u.mimic, &kept_file_index, has_loops);
    apply_mimics(
        cx,
        &tree,
        path,
        span,
        &u.mimic,
        &kept_file_index,
        &lock_value,
        &mut uses,
    );
    // Named frames: the given links, or the tips, or the leaves.
    let frame_links: Vec<(String, Option<Span>)> = match &us.frames {
        Some(names) => names
            .iter()
            .map(|n| (n.text.clone(), Some(n.span)))
            .collect(),
        None if !us.tips.is_empty() => us
            .tips
            .iter()
            .map(|n| (n.text.clone(), Some(n.span)))
            .collect(),
        None => (0..tree.links.len())
            .filter(|&l| keep[l] && !tree.joints.iter().any(|j| j.parent == Some(l)))
            .map(|l| (tree.links[l].name.clone(), None))
            .collect(),
    };
    for (name, s) in frame_links {
        match find(&tree, &name) {
            Some(l) if keep[l] => tree.frames.push(RawFrame {
                name,
                link: l,
                placement: Placement::IDENTITY,
            }),
            _ => {
                let kept: Vec<String> = (tree.links.iter().enumerate())
                    .filter(|&(l, _)| keep[l])
                    .map(|(_, k)| k.name.clone())
                    .collect();
                let hint = suggest::hint(&name, &kept);
                cx.error(
                    s.unwrap_or(span),
                    format!(
                        "the kept tree of `{}` has no link `{name}`{hint}",
                        path.text
                    ),
                )
            }
        }
    }
    let provenance = vec![
        String::new(),
        format!(
            "Read at compile time from `{}` (robot `{}`), root link `{}`.",
            path.text, u.robot, tree.links[root].name
        ),
    ];
    let abs = std::fs::canonicalize(&full)
        .unwrap_or(full)
        .to_string_lossy()
        .into_owned();
    Some((tree, uses, provenance, Some(abs)))
}

fn entry_map<'a>(
    cx: &mut Cx,
    body: &'a [Entry],
    allowed: &[&str],
    what: &str,
) -> HashMap<String, &'a Entry> {
    let mut out = HashMap::new();
    for e in body {
        let k = e.key.to_string();
        if !allowed.contains(&k.as_str()) {
            cx.error(
                e.key.span(),
                format!(
                    "unknown field `{k}` of {what} (expected one of: {})",
                    allowed.join(", ")
                ),
            );
        } else if out.insert(k.clone(), e).is_some() {
            cx.error(e.key.span(), format!("field `{k}` is given twice"));
        }
    }
    out
}

fn from_dsl(
    cx: &mut Cx,
    input: &Input,
    active: &mut Vec<String>,
    independent: &mut Vec<Name>,
) -> Tree {
    let mut tree = Tree {
        links: Vec::new(),
        joints: Vec::new(),
        frames: Vec::new(),
    };
    dsl_links(cx, input, &mut tree);
    dsl_joints(cx, input, &mut tree, active, independent);
    let spans: HashMap<String, Span> = (input.items.iter())
        .filter_map(|i| match i {
            Item::Joint { name, .. } => Some((crate::frontend::naming::name(name), name.span())),
            _ => None,
        })
        .collect();
    check_floating(cx, &tree, &spans);
    check_connected(cx, &tree);
    dsl_frames(cx, input, &mut tree);
    tree
}

fn find(tree: &Tree, n: &str) -> Option<usize> {
    tree.links.iter().position(|l| l.name == n)
}

/// The `link` items.
fn dsl_links(cx: &mut Cx, input: &Input, tree: &mut Tree) {
    for item in &input.items {
        let Item::Link { name, body } = item else {
            continue;
        };
        let n = crate::frontend::naming::name(name);
        if n == "ground" {
            cx.error(
                name.span(),
                "`ground` is the fixed world; a link cannot be called so",
            );
            continue;
        }
        if tree.links.iter().any(|l| l.name == n) {
            cx.error(name.span(), format!("link `{n}` is declared twice"));
            continue;
        }
        let f = entry_map(cx, body, &["mass", "inertia", "cog"], "a link");
        let mass = match f.get("mass") {
            Some(e) => cx.value(&e.value),
            None => {
                cx.error(name.span(), format!("link `{n}` needs `mass`"));
                None
            }
        };
        if let (Some(m), Some(e)) = (&mass, f.get("mass"))
            && m.number().is_some_and(|x| x.is_nan() || x <= 0.0)
        {
            cx.error_on(&e.value, "the mass must be positive");
        }
        let inertia = match f.get("inertia") {
            Some(e) => cx.values(&e.value, &[3, 6]).map(|v| {
                let z = || Value::Lit(0.0);
                let [ixx, ixy, ixz, iyy, iyz, izz] = if v.len() == 3 {
                    [v[0].clone(), z(), z(), v[1].clone(), z(), v[2].clone()]
                } else {
                    [
                        v[0].clone(),
                        v[1].clone(),
                        v[2].clone(),
                        v[3].clone(),
                        v[4].clone(),
                        v[5].clone(),
                    ]
                };
                [
                    [ixx, ixy.clone(), ixz.clone()],
                    [ixy, iyy, iyz.clone()],
                    [ixz, iyz, izz],
                ]
            }),
            None => {
                cx.error(name.span(), format!("link `{n}` needs `inertia` ([ixx, iyy, izz] or [ixx, ixy, ixz, iyy, iyz, izz], about the COG)"));
                None
            }
        };
        if let (Some(i), Some(e)) = (&inertia, f.get("inertia")) {
            if [0, 1, 2]
                .iter()
                .any(|&k| i[k][k].number().is_some_and(|x| x.is_nan() || x <= 0.0))
            {
                cx.error_on(
                    &e.value,
                    "the principal moments ixx, iyy, izz must be positive",
                );
            } else if let Some(msg) = physical_inertia(i) {
                cx.error_on(&e.value, msg);
            }
        }
        let com = match f.get("cog") {
            Some(e) => cx
                .values(&e.value, &[3])
                .map(|v| [v[0].clone(), v[1].clone(), v[2].clone()]),
            None => Some([Value::Lit(0.0), Value::Lit(0.0), Value::Lit(0.0)]),
        };
        tree.links.push(RawLink {
            name: n,
            inertial: match (mass, inertia, com) {
                (Some(mass), Some(inertia), Some(com)) => Some(Inertial { mass, com, inertia }),
                _ => None,
            },
            origin: Origin {
                span: name.span(),
                line: None,
            },
        });
    }
}

/// The `joint` items; `active` collects the names of the actuated ones, `independent` those
/// marked `independent`.
fn dsl_joints(
    cx: &mut Cx,
    input: &Input,
    tree: &mut Tree,
    active: &mut Vec<String>,
    independent: &mut Vec<Name>,
) {
    let mut child_of: Vec<Option<String>> = vec![None; tree.links.len()];
    for item in &input.items {
        let Item::Joint { name, kind, body } = item else {
            continue;
        };
        let n = crate::frontend::naming::name(name);
        if tree.joints.iter().any(|j| j.name == n) {
            cx.error(name.span(), format!("joint `{n}` is declared twice"));
            continue;
        }
        let k = match kind.to_string().as_str() {
            "revolute" => RawKind::Moving(JointKind::Revolute),
            "prismatic" => RawKind::Moving(JointKind::Prismatic),
            "fixed" => RawKind::Fixed,
            "free" => RawKind::Moving(JointKind::Free),
            "spherical" => RawKind::Moving(JointKind::Spherical),
            other => {
                cx.error(
                    kind.span(),
                    format!(
                        "unknown joint kind `{other}` (expected revolute, prismatic, fixed, spherical or free)"
                    ),
                );
                continue;
            }
        };
        if k == RawKind::Moving(JointKind::Free) {
            free_joint(cx, tree, name, &n, body, &mut child_of);
            continue;
        }
        let f = entry_map(
            cx,
            body,
            &[
                "parent",
                "child",
                "xyz",
                "rpy",
                "axis",
                "active",
                "independent",
            ],
            "a joint",
        );
        let spherical = k == RawKind::Moving(JointKind::Spherical);
        if spherical {
            // A ball joint's coordinates are a quaternion: none of the scalar-joint fields.
            for (key, why) in [
                (
                    "axis",
                    "a spherical joint has no axis: it turns about every axis of its joint frame",
                ),
                (
                    "independent",
                    "a spherical joint cannot be `independent`: closed loops take scalar coordinates only",
                ),
                (
                    "active",
                    "a spherical joint cannot be `active`: closed loops take scalar coordinates only",
                ),
            ] {
                if let Some(e) = f.get(key) {
                    cx.error(e.key.span(), why);
                }
            }
        }
        if let Some(e) = f.get("active").filter(|_| !spherical) {
            match (&e.value, k) {
                (_, RawKind::Fixed) => cx.error(e.key.span(), "a fixed joint cannot be active"),
                (
                    Expr::Lit(syn::ExprLit {
                        lit: Lit::Bool(b), ..
                    }),
                    _,
                ) => {
                    if b.value {
                        active.push(n.clone());
                    }
                }
                _ => cx.error_on(&e.value, "expected `active` or `active: true`/`false`"),
            }
        }
        if let Some(e) = f.get("independent").filter(|_| !spherical) {
            match (&e.value, k) {
                (_, RawKind::Fixed) => cx.error(
                    e.key.span(),
                    "a fixed joint is not a coordinate, so it cannot be independent",
                ),
                (
                    Expr::Lit(syn::ExprLit {
                        lit: Lit::Bool(b), ..
                    }),
                    _,
                ) => {
                    if b.value {
                        independent.push(Name {
                            text: n.clone(),
                            span: e.key.span(),
                        });
                    }
                }
                _ => cx.error_on(
                    &e.value,
                    "expected `independent` or `independent: true`/`false`",
                ),
            }
        }
        let link_field = |cx: &mut Cx, key: &str, ground_ok: bool| {
            cx.link_ref(tree, f.get(key).map(|e| &e.value), ground_ok, || {
                (name.span(), format!("joint `{n}` needs `{key}`"))
            })
        };
        let parent = link_field(cx, "parent", true);
        let child = link_field(cx, "child", false).flatten();
        let xyz = f.get("xyz").map_or(Some([0.0; 3]), |e| cx.vec3(&e.value));
        let rpy = f.get("rpy").map_or(Some([0.0; 3]), |e| cx.vec3(&e.value));
        let axis = match (k, f.get("axis")) {
            // Reported above; the joint frame's z stands in (never used).
            (RawKind::Moving(JointKind::Spherical), _) => Some([0.0, 0.0, 1.0]),
            (RawKind::Fixed, Some(e)) => {
                cx.error(e.key.span(), "a fixed joint has no axis");
                None
            }
            (RawKind::Fixed, None) => Some([1.0, 0.0, 0.0]),
            (_, None) => {
                cx.error(
                    name.span(),
                    format!("joint `{n}` needs `axis: [x, y, z]` (in the joint frame)"),
                );
                None
            }
            (_, Some(e)) => cx.vec3(&e.value).and_then(|v| {
                let norm = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                if norm < 1e-12 {
                    cx.error_on(&e.value, "the axis must not be zero");
                    None
                } else {
                    Some(v.map(|x| x / norm))
                }
            }),
        };
        let (Some(parent), Some(child), Some(xyz), Some(rpy), Some(axis)) =
            (parent, child, xyz, rpy, axis)
        else {
            continue;
        };
        if parent == Some(child) {
            cx.error(
                name.span(),
                format!(
                    "joint `{n}` connects link `{}` to itself",
                    tree.links[child].name
                ),
            );
            continue;
        }
        if !claim_child(cx, tree, name, &n, child, &mut child_of) {
            continue;
        }
        tree.joints.push(RawJoint {
            name: n,
            kind: k,
            parent,
            child,
            placement: Placement::from_xyz_rpy(xyz, rpy),
            axis,
        });
    }
}

/// Records joint `n` as the parent joint of `child`, or reports that the link has one already
/// (a tree gives every link one parent).
fn claim_child(
    cx: &mut Cx,
    tree: &Tree,
    name: &syn::Ident,
    n: &str,
    child: usize,
    child_of: &mut [Option<String>],
) -> bool {
    if let Some(other) = &child_of[child] {
        cx.error(
            name.span(),
            format!(
                "link `{}` already has the parent joint `{other}` (a tree gives every link one parent)",
                tree.links[child].name
            ),
        );
        return false;
    }
    child_of[child] = Some(n.to_string());
    true
}

/// `joint NAME: free { child: LINK }` (`parent: ground` may be written): the floating base. Its
/// pose is the configuration, so it takes no placement or axis; it must be the only joint from
/// the ground (checked with the other tree checks in [`check_floating`]).
fn free_joint(
    cx: &mut Cx,
    tree: &mut Tree,
    name: &syn::Ident,
    n: &str,
    body: &[Entry],
    child_of: &mut [Option<String>],
) {
    let f = entry_map(cx, body, &["parent", "child"], "a free joint");
    if let Some(e) = f.get("parent") {
        match cx.link_ref(tree, Some(&e.value), true, || (name.span(), String::new())) {
            Some(None) => {}
            Some(Some(_)) => {
                cx.error_on(
                    &e.value,
                    "a free joint moves the floating base relative to the ground: its parent is `ground`",
                );
                return;
            }
            None => return,
        }
    }
    let child = cx.link_ref(tree, f.get("child").map(|e| &e.value), false, || {
        (name.span(), format!("joint `{n}` needs `child`"))
    });
    let Some(Some(child)) = child else { return };
    if !claim_child(cx, tree, name, n, child, child_of) {
        return;
    }
    tree.joints.push(RawJoint {
        name: n.to_string(),
        kind: RawKind::Moving(JointKind::Free),
        parent: None,
        child,
        placement: Placement::IDENTITY,
        axis: [0.0, 0.0, 1.0],
    });
}

/// A floating base is the only joint from the ground, and there is at most one.
fn check_floating(cx: &mut Cx, tree: &Tree, spans: &HashMap<String, Span>) {
    let free: Vec<&RawJoint> = (tree.joints.iter())
        .filter(|j| j.kind == RawKind::Moving(JointKind::Free))
        .collect();
    let Some(first) = free.first() else { return };
    for j in &free[1..] {
        cx.error(
            spans.get(&j.name).copied().unwrap_or_else(Span::call_site),
            format!(
                "joint `{}` is a second free joint (`{}` is the first): a mechanism has one floating base",
                j.name, first.name
            ),
        );
    }
    for j in tree.joints.iter().filter(|j| j.parent.is_none()) {
        if j.kind != RawKind::Moving(JointKind::Free) {
            cx.error(
                spans.get(&j.name).copied().unwrap_or_else(Span::call_site),
                format!(
                    "joint `{}` attaches link `{}` to the ground, but `{}` is a floating base: with a free joint, every other link hangs from its child `{}`",
                    j.name, tree.links[j.child].name, first.name, tree.links[first.child].name
                ),
            );
        }
    }
}

/// Every link must hang from the ground through parents.
fn check_connected(cx: &mut Cx, tree: &Tree) {
    // Checked only when the joints
    // are all valid: a joint with a mistake would otherwise leave its child "unconnected" too.
    let valid = cx.ok();
    for (l, link) in tree.links.iter().enumerate().filter(|_| valid) {
        let mut at = l;
        let mut steps = 0;
        loop {
            let Some(j) = tree.joints.iter().find(|j| j.child == at) else {
                if at == l {
                    cx.error(
                        link.origin.span,
                        format!(
                            "link `{}` is not connected to the ground (no joint has it as child)",
                            tree.links[at].name
                        ),
                    );
                }
                break;
            };
            match j.parent {
                None => break,
                Some(p) => at = p,
            }
            steps += 1;
            if steps > tree.links.len() {
                cx.error(
                    link.origin.span,
                    format!("the joints above link `{}` form a cycle", link.name),
                );
                break;
            }
        }
    }
}

/// The `frame` items.
fn dsl_frames(cx: &mut Cx, input: &Input, tree: &mut Tree) {
    for item in &input.items {
        let Item::Frame { name, body } = item else {
            continue;
        };
        let n = crate::frontend::naming::name(name);
        if tree.frames.iter().any(|f| f.name == n) {
            cx.error(name.span(), format!("frame `{n}` is declared twice"));
            continue;
        }
        let f = entry_map(cx, body, &["link", "xyz", "rpy"], "a frame");
        let Some(e) = f.get("link") else {
            cx.error(name.span(), format!("frame `{n}` needs `link`"));
            continue;
        };
        let Some(ln) = cx.string(&e.value) else {
            continue;
        };
        let Some(link) = find(tree, &ln.text) else {
            let known = link_names(tree);
            cx.unknown(ln.span, "link", &ln.text, &known);
            continue;
        };
        let xyz = f.get("xyz").map_or(Some([0.0; 3]), |e| cx.vec3(&e.value));
        let rpy = f.get("rpy").map_or(Some([0.0; 3]), |e| cx.vec3(&e.value));
        if let (Some(xyz), Some(rpy)) = (xyz, rpy) {
            tree.frames.push(RawFrame {
                name: n,
                link,
                placement: Placement::from_xyz_rpy(xyz, rpy),
            });
        }
    }
}

/// The `loop` items, on the links of `tree` (DSL links or the URDF's).
fn loops_from(cx: &mut Cx, input: &Input, tree: &Tree) -> Vec<RawLoop> {
    let mut out: Vec<RawLoop> = Vec::new();
    for item in &input.items {
        let Item::Loop { name, kind, body } = item else {
            continue;
        };
        let n = crate::frontend::naming::name(name);
        if out.iter().any(|l| l.name == n) || tree.joints.iter().any(|j| j.name == n) {
            cx.error(name.span(), format!("joint `{n}` is declared twice"));
            continue;
        }
        let kind = match kind.to_string().as_str() {
            "revolute" => model::LoopKind::Revolute,
            "spherical" => model::LoopKind::Spherical,
            "prismatic" => model::LoopKind::Prismatic,
            "fixed" => model::LoopKind::Fixed,
            other => {
                cx.error(
                    kind.span(),
                    format!(
                        "unknown loop joint kind `{other}` (expected revolute, spherical, prismatic or fixed)"
                    ),
                );
                continue;
            }
        };
        let f = entry_map(
            cx,
            body,
            &[
                "parent",
                "child",
                "xyz",
                "child_xyz",
                "rpy",
                "axis",
                "child_axis",
                "child_rpy",
            ],
            "a loop joint",
        );
        let link = |cx: &mut Cx, key: &str, ground_ok: bool| {
            cx.link_ref(tree, f.get(key).map(|e| &e.value), ground_ok, || {
                (name.span(), format!("loop `{n}` needs `{key}`"))
            })
        };
        let parent = link(cx, "parent", true);
        let child = link(cx, "child", false).flatten();
        // A point given as `[x, y, z]`, or as the name of a `frame` on that link (its origin).
        let point = |cx: &mut Cx, key: &str, link: Option<Option<usize>>| {
            let Some(e) = f.get(key) else {
                return Some([0.0; 3]);
            };
            if !matches!(e.value, Expr::Path(_)) {
                return cx.vec3(&e.value);
            }
            let nm = cx.string(&e.value)?;
            let Some(fr) = tree.frames.iter().find(|fr| fr.name == nm.text) else {
                let known: Vec<String> = tree.frames.iter().map(|fr| fr.name.clone()).collect();
                cx.unknown(nm.span, "frame", &nm.text, &known);
                return None;
            };
            // `link` is `None` when the link itself failed (reported already).
            match link? {
                Some(l) if l == fr.link => Some(fr.placement.xyz),
                other => {
                    let at = other.map_or("the ground".to_string(), |l| {
                        format!("link `{}`", tree.links[l].name)
                    });
                    cx.error(
                        nm.span,
                        format!(
                            "frame `{}` is on link `{}`, but `{key}` is a point of {at}",
                            fr.name, tree.links[fr.link].name
                        ),
                    );
                    None
                }
            }
        };
        let xyz = point(cx, "xyz", parent);
        let child_xyz = point(cx, "child_xyz", child.map(Some));
        let rpy = f.get("rpy").map_or(Some([0.0; 3]), |e| cx.vec3(&e.value));
        let child_rpy = f.get("child_rpy").map(|e| cx.vec3(&e.value));
        let unit = |cx: &mut Cx, key: &str| -> Option<Option<[f64; 3]>> {
            let Some(e) = f.get(key) else {
                return Some(None);
            };
            let v = cx.vec3(&e.value)?;
            let norm = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if norm < 1e-12 {
                cx.error_on(&e.value, "the axis must not be zero");
                return None;
            }
            Some(Some(v.map(|x| x / norm)))
        };
        let axis = unit(cx, "axis");
        let child_axis = unit(cx, "child_axis");
        let (
            Some(parent),
            Some(child),
            Some(xyz),
            Some(child_xyz),
            Some(rpy),
            Some(axis),
            Some(child_axis),
        ) = (parent, child, xyz, child_xyz, rpy, axis, child_axis)
        else {
            continue;
        };
        let placement = Placement::from_xyz_rpy(xyz, rpy);
        use model::LoopKind as K;
        let axis = match (kind, axis) {
            (K::Revolute | K::Prismatic, Some(a)) => a,
            (K::Revolute | K::Prismatic, None) => {
                cx.error(
                    name.span(),
                    format!("loop `{n}` needs `axis: [x, y, z]` (in the joint frame)"),
                );
                continue;
            }
            (K::Spherical | K::Fixed, None) => [0.0, 0.0, 1.0],
            (K::Spherical | K::Fixed, Some(_)) => {
                cx.error(
                    f["axis"].key.span(),
                    format!("a {} loop joint has no axis", kind.word()),
                );
                continue;
            }
        };
        if kind != K::Revolute && child_axis.is_some() {
            cx.error(
                f["child_axis"].key.span(),
                if kind == K::Spherical {
                    "a spherical loop joint has no axis"
                } else {
                    "`child_axis` belongs to a revolute loop joint (prismatic and fixed ones take `child_rpy`)"
                },
            );
            continue;
        }
        let child_rpy = match (kind, child_rpy) {
            (_, Some(None)) => continue,
            (K::Prismatic | K::Fixed, Some(Some(r))) => r,
            (K::Prismatic | K::Fixed, None) => rpy,
            (K::Revolute | K::Spherical, Some(Some(_))) => {
                cx.error(
                    f["child_rpy"].key.span(),
                    "`child_rpy` belongs to a prismatic or fixed loop joint (a revolute one takes `child_axis`)",
                );
                continue;
            }
            (K::Revolute | K::Spherical, None) => [0.0; 3],
        };
        let child_axis = child_axis.unwrap_or_else(|| {
            let r = &placement.rot;
            [0, 1, 2].map(|i| (0..3).map(|k| r[i][k] * axis[k]).sum())
        });
        if parent == Some(child) {
            cx.error(
                name.span(),
                format!(
                    "loop `{n}` connects link `{}` to itself",
                    tree.links[child].name
                ),
            );
            continue;
        }
        out.push(RawLoop {
            name: n,
            kind,
            parent,
            child,
            placement,
            child_xyz,
            axis,
            child_axis,
            child_rot: Placement::from_xyz_rpy([0.0; 3], child_rpy).rot,
            origin: Origin {
                span: name.span(),
                line: None,
            },
        });
    }
    out
}

fn link_names(tree: &Tree) -> Vec<String> {
    tree.links.iter().map(|l| l.name.clone()).collect()
}

/// The joints a name may refer to (not the floating base's free-flyer).
fn joint_names(tree: &Tree) -> Vec<String> {
    (tree.joints.iter())
        .filter(|j| j.kind != RawKind::Moving(JointKind::Free))
        .map(|j| j.name.clone())
        .collect()
}

/// Why a numeric inertia (about the COG) cannot belong to a rigid body, if it cannot: its
/// principal moments must be positive and obey the triangle inequality `I1 + I2 ≥ I3` (a mass
/// distribution's moments are sums of squared distances to the axes). Inertias with
/// parameters are not checked.
#[allow(clippy::needless_range_loop)] // index loops read as the matrix formulas
fn physical_inertia(i: &[[Value; 3]; 3]) -> Option<String> {
    let mut m = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            m[r][c] = i[r][c].number()?;
        }
    }
    let mut p = principal_moments(m);
    p.sort_by(f64::total_cmp);
    let scale = p.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
    if p.iter().any(|&x| x <= 1e-12 * scale) {
        return Some(format!(
            "this inertia is not positive definite (principal moments {:.4e}, {:.4e}, {:.4e})",
            p[0], p[1], p[2]
        ));
    }
    for k in 0..3 {
        let (a, b, c) = (p[k], p[(k + 1) % 3], p[(k + 2) % 3]);
        if a + b < c * (1.0 - 1e-9) {
            return Some(format!(
                "no rigid body has this inertia: its principal moments {a:.4e}, {b:.4e}, {c:.4e} break the triangle inequality ({a:.4e} + {b:.4e} < {c:.4e})"
            ));
        }
    }
    None
}

/// Eigenvalues of a symmetric 3 × 3 matrix by cyclic Jacobi rotations.
#[allow(clippy::needless_range_loop)] // index loops read as the matrix formulas
fn principal_moments(mut m: [[f64; 3]; 3]) -> [f64; 3] {
    for _ in 0..50 {
        let off = m[0][1].abs() + m[0][2].abs() + m[1][2].abs();
        if off <= 1e-15 * (m[0][0].abs() + m[1][1].abs() + m[2][2].abs()) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if m[p][q] == 0.0 {
                continue;
            }
            let theta = (m[q][q] - m[p][p]) / (2.0 * m[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // m ← Jᵀ m J with the rotation J in the (p, q) plane.
            for k in 0..3 {
                let (mkp, mkq) = (m[k][p], m[k][q]);
                m[k][p] = c * mkp - s * mkq;
                m[k][q] = s * mkp + c * mkq;
            }
            for k in 0..3 {
                let (mpk, mqk) = (m[p][k], m[q][k]);
                m[p][k] = c * mpk - s * mqk;
                m[q][k] = s * mpk + c * mqk;
            }
        }
    }
    [m[0][0], m[1][1], m[2][2]]
}

/// Principal moments (ascending) of the inertia about the common COG of numeric parts, by the
/// parallel-axis theorem; `None` when a part uses a parameter or there is no mass.
#[allow(clippy::needless_range_loop)] // index loops read as the matrix formulas
fn merged_moments(parts: &[model::Part]) -> Option<[f64; 3]> {
    let mut placed = Vec::new();
    for part in parts {
        let m = part.inertial.mass.number()?;
        let mut com = [0.0; 3];
        for (c, v) in com.iter_mut().zip(&part.inertial.com) {
            *c = v.number()?;
        }
        let mut i = [[0.0; 3]; 3];
        for r in 0..3 {
            for c in 0..3 {
                i[r][c] = part.inertial.inertia[r][c].number()?;
            }
        }
        let rot = part.placement.rot;
        let mut c_body = part.placement.xyz;
        for r in 0..3 {
            for k in 0..3 {
                c_body[r] += rot[r][k] * com[k];
            }
        }
        // R I Rᵀ.
        let mut ri = [[0.0; 3]; 3];
        for r in 0..3 {
            for c in 0..3 {
                ri[r][c] = (0..3)
                    .map(|k| (0..3).map(|l| rot[r][k] * i[k][l] * rot[c][l]).sum::<f64>())
                    .sum();
            }
        }
        placed.push((m, c_body, ri));
    }
    let mass: f64 = placed.iter().map(|p| p.0).sum();
    if mass <= 0.0 {
        return None;
    }
    let com: [f64; 3] =
        std::array::from_fn(|r| placed.iter().map(|p| p.0 * p.1[r]).sum::<f64>() / mass);
    let mut total = [[0.0; 3]; 3];
    for (m, c, i) in &placed {
        let d = [c[0] - com[0], c[1] - com[1], c[2] - com[2]];
        let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        for r in 0..3 {
            for k in 0..3 {
                let shift = if r == k {
                    d2 - d[r] * d[k]
                } else {
                    -d[r] * d[k]
                };
                total[r][k] += i[r][k] + m * shift;
            }
        }
    }
    let mut p = principal_moments(total);
    p.sort_by(f64::total_cmp);
    Some(p)
}
