//! URDF (the subset a rigid tree needs) to a [`Tree`]: links with `<inertial>`, joints of type
//! `revolute`, `continuous`, `prismatic` and `fixed` with `<origin>`, `<parent>`, `<child>`,
//! `<axis>`. Visual, collision, limits, dynamics, transmissions, materials and Gazebo
//! extensions are ignored. Every error carries the file's line.

use super::model::JointKind;
use super::model::{
    Inertial, Origin, Placement, RawFrame, RawJoint, RawKind, RawLink, Tree, Value,
};
use super::xml::{self, Element};

/// An error in the file, with its line.
#[derive(Debug)]
pub struct UrdfError {
    pub line: usize,
    pub message: String,
}

fn err<T>(line: usize, message: impl Into<String>) -> Result<T, UrdfError> {
    Err(UrdfError {
        line,
        message: message.into(),
    })
}

/// A `<mimic joint multiplier offset>` element: `θ = multiplier·θ_joint + offset`.
#[derive(Debug)]
pub struct Mimic {
    pub line: usize,
    pub joint: String,
    pub multiplier: f64,
    pub offset: f64,
}

/// A parsed URDF: the tree (joint `k` of the file is `tree.joints[k]`), and per joint its
/// `<mimic>` if it has one.
pub struct Urdf {
    pub robot: String,
    pub tree: Tree,
    pub mimic: Vec<Option<Mimic>>,
}

fn numbers<const K: usize>(
    e: &Element,
    attr: &str,
    default: [f64; K],
) -> Result<[f64; K], UrdfError> {
    let Some(text) = e.attr(attr) else {
        return Ok(default);
    };
    let vals: Vec<f64> = text
        .split_whitespace()
        .map(|t| t.parse::<f64>())
        .collect::<Result<_, _>>()
        .or_else(|_| {
            err(
                e.line,
                format!(
                    "<{}> attribute `{attr}=\"{text}\"` is not a list of numbers",
                    e.name
                ),
            )
        })?;
    if vals.len() != K || vals.iter().any(|v| !v.is_finite()) {
        return err(
            e.line,
            format!(
                "<{}> attribute `{attr}` needs {K} finite numbers, found `{text}`",
                e.name
            ),
        );
    }
    let mut out = [0.0; K];
    out.copy_from_slice(&vals);
    Ok(out)
}

fn number(e: &Element, attr: &str) -> Result<f64, UrdfError> {
    let [x] = match e.attr(attr) {
        Some(_) => numbers::<1>(e, attr, [0.0])?,
        None => return err(e.line, format!("<{}> has no `{attr}` attribute", e.name)),
    };
    Ok(x)
}

fn origin(e: &Element) -> Result<Placement, UrdfError> {
    match e.child("origin") {
        None => Ok(Placement::IDENTITY),
        Some(o) => Ok(Placement::from_xyz_rpy(
            numbers(o, "xyz", [0.0; 3])?,
            numbers(o, "rpy", [0.0; 3])?,
        )),
    }
}

fn inertial(link: &Element) -> Result<Option<Inertial>, UrdfError> {
    let Some(i) = link.child("inertial") else {
        return Ok(None);
    };
    let place = origin(i)?;
    let Some(m) = i.child("mass") else {
        return err(i.line, "<inertial> has no <mass>");
    };
    let mass = number(m, "value")?;
    if mass.is_nan() || mass < 0.0 {
        return err(m.line, format!("mass {mass} is negative"));
    }
    let Some(t) = i.child("inertia") else {
        return err(i.line, "<inertial> has no <inertia>");
    };
    let mut v = [0.0; 6];
    for (k, name) in ["ixx", "ixy", "ixz", "iyy", "iyz", "izz"]
        .iter()
        .enumerate()
    {
        v[k] = number(t, name)?;
    }
    let [ixx, ixy, ixz, iyy, iyz, izz] = v;
    let local = [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]];
    // Inertia of the inertial frame, expressed in the link frame: R I Rᵀ.
    let r = place.rot;
    let mut rot = [[0.0; 3]; 3];
    for a in 0..3 {
        for b in 0..3 {
            rot[a][b] = (0..3)
                .flat_map(|c| (0..3).map(move |d| (c, d)))
                .map(|(c, d)| r[a][c] * local[c][d] * r[b][d])
                .sum();
        }
    }
    Ok(Some(Inertial {
        mass: Value::Lit(mass),
        com: place.xyz.map(Value::Lit),
        inertia: rot.map(|row| row.map(Value::Lit)),
    }))
}

/// Reads a URDF document. `span` is where errors of later phases point.
pub fn read(text: &str, span: proc_macro2::Span) -> Result<Urdf, UrdfError> {
    let root = xml::parse(text).map_err(|e| UrdfError {
        line: e.line,
        message: format!("XML: {}", e.message),
    })?;
    if root.name != "robot" {
        return err(
            root.line,
            format!("the root element is <{}>, not <robot>", root.name),
        );
    }
    let mut links: Vec<RawLink> = Vec::new();
    let mut link_lines = Vec::new();
    for l in root.children_named("link") {
        let Some(name) = l.attr("name") else {
            return err(l.line, "<link> has no `name`");
        };
        if links.iter().any(|x| x.name == name) {
            return err(l.line, format!("link `{name}` is defined twice"));
        }
        links.push(RawLink {
            name: name.to_string(),
            inertial: inertial(l)?,
            origin: Origin {
                span,
                line: Some(l.line),
            },
        });
        link_lines.push(l.line);
    }
    if links.is_empty() {
        return err(root.line, "the <robot> has no <link>");
    }
    let find = |name: &str| links.iter().position(|l| l.name == name);
    let mut joints: Vec<RawJoint> = Vec::new();
    let mut mimic = Vec::new();
    let mut child_of: Vec<Option<usize>> = vec![None; links.len()];
    for j in root.children_named("joint") {
        let Some(name) = j.attr("name") else {
            return err(j.line, "<joint> has no `name`");
        };
        if joints.iter().any(|x| x.name == name) {
            return err(j.line, format!("joint `{name}` is defined twice"));
        }
        let ty = j.attr("type").unwrap_or("");
        let kind = match ty {
            "revolute" | "continuous" => RawKind::Moving(JointKind::Revolute),
            "prismatic" => RawKind::Moving(JointKind::Prismatic),
            "fixed" => RawKind::Fixed,
            "floating" | "planar" => {
                return err(
                    j.line,
                    format!(
                        "joint `{name}` has type `{ty}`, which is not supported (only revolute, continuous, prismatic and fixed joints)"
                    ),
                );
            }
            "" => return err(j.line, format!("joint `{name}` has no `type`")),
            other => {
                return err(
                    j.line,
                    format!("joint `{name}` has the unknown type `{other}`"),
                );
            }
        };
        let link_of = |tag: &str| -> Result<usize, UrdfError> {
            let Some(e) = j.child(tag) else {
                return err(j.line, format!("joint `{name}` has no <{tag}>"));
            };
            let Some(l) = e.attr("link") else {
                return err(e.line, format!("<{tag}> of joint `{name}` has no `link`"));
            };
            find(l).map_or_else(
                || err(e.line, format!("joint `{name}`: unknown {tag} link `{l}`")),
                Ok,
            )
        };
        let parent = link_of("parent")?;
        let child = link_of("child")?;
        if let Some(other) = child_of[child] {
            return err(
                j.line,
                format!(
                    "link `{}` is the child of two joints, `{}` and `{name}` (closed loops cannot be written in URDF)",
                    links[child].name, joints[other].name
                ),
            );
        }
        child_of[child] = Some(joints.len());
        let axis = match j.child("axis") {
            None => [1.0, 0.0, 0.0],
            Some(a) => {
                let v: [f64; 3] = numbers(a, "xyz", [1.0, 0.0, 0.0])?;
                let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                if n < 1e-12 && kind != RawKind::Fixed {
                    return err(a.line, format!("joint `{name}` has a zero axis"));
                }
                if n < 1e-12 { v } else { v.map(|x| x / n) }
            }
        };
        mimic.push(match j.child("mimic") {
            None => None,
            Some(m) => {
                let Some(of) = m.attr("joint") else {
                    return err(m.line, format!("<mimic> of joint `{name}` has no `joint`"));
                };
                let [multiplier] = numbers(m, "multiplier", [1.0])?;
                let [offset] = numbers(m, "offset", [0.0])?;
                Some(Mimic {
                    line: m.line,
                    joint: of.to_string(),
                    multiplier,
                    offset,
                })
            }
        });
        joints.push(RawJoint {
            name: name.to_string(),
            kind,
            parent: Some(parent),
            child,
            placement: origin(j)?,
            axis,
        });
    }
    // A cycle leaves no link without a parent joint, or a component that never reaches one.
    for start in 0..links.len() {
        let mut at = start;
        let mut steps = 0;
        while let Some(j) = child_of[at] {
            at = joints[j].parent.expect("file joints have parents");
            steps += 1;
            if steps > links.len() {
                return err(
                    link_lines[start],
                    format!("the joints above link `{}` form a cycle", links[start].name),
                );
            }
        }
    }
    Ok(Urdf {
        robot: root.attr("name").unwrap_or("").to_string(),
        tree: Tree {
            links,
            joints,
            frames: Vec::<RawFrame>::new(),
        },
        mimic,
    })
}
