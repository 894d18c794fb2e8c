//! URDF (the subset a rigid tree needs) to a [`Tree`]: links with `<inertial>`, joints of type
//! `revolute`, `continuous`, `prismatic` and `fixed` with `<origin>`, `<parent>`, `<child>`,
//! `<axis>` and `<mimic>`. Visual, collision, limits, dynamics, transmissions, materials and
//! Gazebo extensions are ignored.
//!
//! The file is checked as it is read, and every error carries the line it refers to: XML
//! syntax, missing elements and attributes, numbers (finite, and at most [`MAX_MAGNITUDE`] in
//! size), negative masses, empty or duplicate
//! names, unknown or repeated parent/child links, cycles, zero axes of moving joints, joint types
//! other than the four above, and `<mimic>` elements that follow their own joint or form a
//! cycle. (Which link is the root, and whether a mimic's joint is a movable joint of the kept
//! tree, depend on the macro's settings and are checked by the caller.)

use super::model::JointKind;
use super::model::{
    Inertial, Origin, Placement, RawFrame, RawJoint, RawKind, RawLink, Tree, Value,
};
use super::xml::{self, Element};
use std::collections::HashMap;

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

/// Largest magnitude accepted for a number of the file. Lengths, masses and inertias of real
/// robots are far below it in any units, and products of a few of them stay far from `f64`'s
/// range in the symbolic engine (which refuses non-finite constants).
const MAX_MAGNITUDE: f64 = 1e15;

fn numbers<const K: usize>(
    e: &Element,
    attr: &str,
    default: [f64; K],
) -> Result<[f64; K], UrdfError> {
    let Some(text) = e.attr(attr) else {
        return Ok(default);
    };
    let line = e.attr_line(attr);
    let tokens: Vec<&str> = text.split_whitespace().collect();
    if tokens.len() != K {
        let what = if K == 1 {
            "one number".to_string()
        } else {
            format!("{K} numbers")
        };
        return err(
            line,
            format!(
                "<{}> attribute `{attr}=\"{text}\"` needs {what}, found {}",
                e.name,
                tokens.len()
            ),
        );
    }
    let mut out = [0.0; K];
    for (o, t) in out.iter_mut().zip(&tokens) {
        let reason = match t.parse::<f64>() {
            Ok(x) if x.is_finite() && x.abs() <= MAX_MAGNITUDE => {
                *o = x;
                continue;
            }
            Ok(x) if x.is_finite() => {
                format!("is out of range (at most {MAX_MAGNITUDE:e} in size)")
            }
            Ok(_) => "is not a finite number".to_string(),
            Err(_) => "is not a number".to_string(),
        };
        return err(
            line,
            format!("<{}> attribute `{attr}=\"{text}\"`: `{t}` {reason}", e.name),
        );
    }
    Ok(out)
}

fn number(e: &Element, attr: &str) -> Result<f64, UrdfError> {
    if e.attr(attr).is_none() {
        return err(e.line, format!("<{}> has no `{attr}` attribute", e.name));
    }
    let [x] = numbers::<1>(e, attr, [0.0])?;
    Ok(x)
}

/// The `name` of a `<link>` or `<joint>`: present and not empty.
fn name_of(e: &Element) -> Result<&str, UrdfError> {
    match e.attr("name") {
        None => err(e.line, format!("<{}> has no `name`", e.name)),
        Some(n) if n.trim().is_empty() => err(e.line, format!("<{}> has an empty `name`", e.name)),
        Some(n) => Ok(n),
    }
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

fn inertial(link: &Element, name: &str) -> Result<Option<Inertial>, UrdfError> {
    let Some(i) = link.child("inertial") else {
        return Ok(None);
    };
    let place = origin(i)?;
    let Some(m) = i.child("mass") else {
        return err(i.line, format!("<inertial> of link `{name}` has no <mass>"));
    };
    let mass = number(m, "value")?;
    if mass < 0.0 {
        return err(
            m.attr_line("value"),
            format!("link `{name}`: the mass {mass} is negative"),
        );
    }
    let Some(t) = i.child("inertia") else {
        return err(
            i.line,
            format!("<inertial> of link `{name}` has no <inertia>"),
        );
    };
    let mut v = [0.0; 6];
    for (x, attr) in v.iter_mut().zip(["ixx", "ixy", "ixz", "iyy", "iyz", "izz"]) {
        *x = number(t, attr)?;
    }
    let [ixx, ixy, ixz, iyy, iyz, izz] = v;
    let local = [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]];
    // Whether the inertia is positive semi-definite is checked on the merged moving bodies
    // (`build`): published files carry impossible inertias on links fixed to the base.
    // Inertia of the inertial frame, expressed in the link frame: R I Rᵀ.
    let r = place.rot;
    let mut rot = [[0.0; 3]; 3];
    for (a, row) in rot.iter_mut().enumerate() {
        for (b, e) in row.iter_mut().enumerate() {
            *e = (0..3)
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
    let mut link_index: HashMap<String, usize> = HashMap::new();
    for l in root.children_named("link") {
        let name = name_of(l)?;
        if let Some(&k) = link_index.get(name) {
            return err(
                l.line,
                format!(
                    "link `{name}` is defined twice (first on line {})",
                    link_lines[k]
                ),
            );
        }
        links.push(RawLink {
            name: name.to_string(),
            inertial: inertial(l, name)?,
            origin: Origin {
                span,
                line: Some(l.line),
            },
        });
        link_lines.push(l.line);
        link_index.insert(name.to_string(), links.len() - 1);
    }
    if links.is_empty() {
        return err(root.line, "the <robot> has no <link>");
    }
    let find = |name: &str| link_index.get(name).copied();
    let mut joints: Vec<RawJoint> = Vec::new();
    let mut joint_lines = Vec::new();
    let mut joint_index: HashMap<String, usize> = HashMap::new();
    let mut mimic = Vec::new();
    let mut child_of: Vec<Option<usize>> = vec![None; links.len()];
    for j in root.children_named("joint") {
        let name = name_of(j)?;
        if let Some(&k) = joint_index.get(name) {
            return err(
                j.line,
                format!(
                    "joint `{name}` is defined twice (first on line {})",
                    joint_lines[k]
                ),
            );
        }
        let ty = j.attr("type").unwrap_or("");
        let kind = match ty {
            "revolute" | "continuous" => RawKind::Moving(JointKind::Revolute),
            "prismatic" => RawKind::Moving(JointKind::Prismatic),
            "fixed" => RawKind::Fixed,
            "floating" => {
                return err(
                    j.attr_line("type"),
                    format!(
                        "joint `{name}` has type `floating`, which is not read from the file: float its child link with `root: \"<child>\"; base: floating;`"
                    ),
                );
            }
            "planar" => {
                return err(
                    j.attr_line("type"),
                    format!(
                        "joint `{name}` has type `{ty}`, which is not supported (only revolute, continuous, prismatic and fixed joints)"
                    ),
                );
            }
            "" => return err(j.line, format!("joint `{name}` has no `type`")),
            other => {
                return err(
                    j.attr_line("type"),
                    format!(
                        "joint `{name}` has the unknown type `{other}` (URDF's types are revolute, continuous, prismatic, fixed, floating and planar)"
                    ),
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
                || {
                    err(
                        e.attr_line("link"),
                        format!("joint `{name}`: unknown {tag} link `{l}`"),
                    )
                },
                Ok,
            )
        };
        let parent = link_of("parent")?;
        let child = link_of("child")?;
        if parent == child {
            return err(
                j.line,
                format!(
                    "joint `{name}` has link `{}` as both its parent and its child",
                    links[child].name
                ),
            );
        }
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
                    return err(
                        a.attr_line("xyz"),
                        format!("joint `{name}` has a zero axis"),
                    );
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
                if of == name {
                    return err(
                        m.attr_line("joint"),
                        format!("joint `{name}` mimics itself"),
                    );
                }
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
        joint_lines.push(j.line);
        joint_index.insert(name.to_string(), joints.len() - 1);
    }
    check_joint_cycles(&links, &link_lines, &joints, &joint_lines, &child_of)?;
    check_mimic_cycles(&joints, &joint_lines, &joint_index, &mimic)?;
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

/// Each link has at most one parent joint, so following parents from any link either ends at a
/// root or runs around a cycle, which is then reported once, naming its joints.
fn check_joint_cycles(
    links: &[RawLink],
    link_lines: &[usize],
    joints: &[RawJoint],
    joint_lines: &[usize],
    child_of: &[Option<usize>],
) -> Result<(), UrdfError> {
    for (start, &start_line) in link_lines.iter().enumerate() {
        let mut at = start;
        let mut steps = 0;
        while let Some(j) = child_of[at] {
            at = joints[j].parent.unwrap_or(at);
            steps += 1;
            if steps > links.len() {
                // `at` is on the cycle: collect it in file order of its joints.
                let mut cycle = Vec::new();
                let mut l = at;
                while let Some(j) = child_of[l] {
                    cycle.push(j);
                    l = joints[j].parent.unwrap_or(at);
                    if l == at || cycle.len() > links.len() {
                        break;
                    }
                }
                cycle.sort_unstable();
                let names: Vec<String> = cycle
                    .iter()
                    .map(|&j| format!("`{}`", joints[j].name))
                    .collect();
                return err(
                    cycle.first().map_or(start_line, |&j| joint_lines[j]),
                    format!(
                        "the joints {} form a cycle (a tree has one root link, which is no joint's child)",
                        names.join(", ")
                    ),
                );
            }
        }
    }
    Ok(())
}

/// Mimic chains that come back to where they started.
fn check_mimic_cycles(
    joints: &[RawJoint],
    joint_lines: &[usize],
    joint_index: &HashMap<String, usize>,
    mimic: &[Option<Mimic>],
) -> Result<(), UrdfError> {
    for start in 0..joints.len() {
        let mut at = start;
        let mut steps = 0;
        while let Some(next) = mimic[at]
            .as_ref()
            .and_then(|m| joint_index.get(&m.joint).copied())
        {
            at = next;
            steps += 1;
            if at == start {
                let line = mimic[start].as_ref().map_or(joint_lines[start], |m| m.line);
                return err(
                    line,
                    format!(
                        "the <mimic> elements of joint `{}` and the joints it follows form a cycle",
                        joints[start].name
                    ),
                );
            }
            if steps > joints.len() {
                break; // a cycle further on, reported from one of its own joints
            }
        }
    }
    Ok(())
}

#[cfg(test)]
#[path = "urdf_tests.rs"]
mod tests;
