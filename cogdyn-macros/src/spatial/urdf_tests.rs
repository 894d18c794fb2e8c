//! Unit tests of the URDF reader: every bad input is an error with its line and reason (never
//! a panic), and massless links merge without dividing by their zero mass.

use super::super::model::{self, Use};
use super::read;
use proc_macro2::Span;
use quote::quote;

const INERTIAL: &str = r#"<inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>"#;

/// A robot with `base`, then the given lines (`{I}` stands for a valid `<inertial>`).
fn doc(body: &str) -> String {
    format!(
        "<?xml version=\"1.0\"?>\n<robot name=\"r\">\n<link name=\"base\"/>\n{}\n</robot>\n",
        body.replace("{I}", INERTIAL)
    )
}

/// The error of reading `text`: (line, message).
fn read_err(text: &str) -> (usize, String) {
    match read(text, Span::call_site()) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => (e.line, e.message),
    }
}

#[track_caller]
fn assert_err(body: &str, line: usize, reason: &str) {
    let text = doc(body);
    let (l, m) = read_err(&text);
    assert!(
        m.contains(reason),
        "expected `{reason}`, got `{m}` (line {l}) for:\n{text}"
    );
    assert_eq!(l, line, "line of `{m}` for:\n{text}");
}

/// The whole macro on a file holding `text`: the text of its output (a `compile_error!` on
/// failure) and the file's path.
fn expand_file(name: &str, text: &str, settings: proc_macro2::TokenStream) -> (String, String) {
    let dir = std::env::temp_dir().join(format!("cogdyn-urdf-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.urdf"));
    std::fs::write(&path, text).unwrap();
    let p = path.to_str().unwrap().to_string();
    let out = super::super::expand(quote! { pub struct R; urdf: #p; #settings });
    (out.to_string(), p)
}

// Lines below: 1 `<?xml`, 2 `<robot>`, 3 `<link name="base"/>`, 4 the first line of `body`.

#[test]
fn non_finite_and_malformed_numbers() {
    for bad in ["nan", "NaN", "inf", "-inf", "infinity", "1e999", "-1e400"] {
        assert_err(
            &format!("<link name=\"a\">\n<inertial><mass value=\"{bad}\"/></inertial></link>"),
            5,
            &format!("`{bad}` is not a finite number"),
        );
        assert_err(
            &format!(
                "<link name=\"a\">{{I}}</link>\n<joint name=\"j\" type=\"revolute\">\n<origin xyz=\"0 {bad} 0\"/>\n<parent link=\"base\"/><child link=\"a\"/></joint>"
            ),
            6,
            &format!("<origin> attribute `xyz=\"0 {bad} 0\"`: `{bad}` is not a finite number"),
        );
    }
    assert_err(
        "<link name=\"a\">\n<inertial><mass value=\"1e16\"/></inertial></link>",
        5,
        "`1e16` is out of range",
    );
    assert_err(
        "<link name=\"a\">\n<inertial><mass value=\"one\"/></inertial></link>",
        5,
        "`one` is not a number",
    );
    assert_err(
        "<link name=\"a\">\n<inertial><mass value=\"\"/></inertial></link>",
        5,
        "needs one number, found 0",
    );
    assert_err(
        "<link name=\"a\">{I}</link>\n<joint name=\"j\" type=\"fixed\"><parent link=\"base\"/><child link=\"a\"/>\n<origin rpy=\"0 0\"/></joint>",
        6,
        "`rpy=\"0 0\"` needs 3 numbers, found 2",
    );
    // Every attribute holding numbers: inertia entries, axis, mimic factors.
    assert_err(
        "<link name=\"a\"><inertial><mass value=\"1\"/>\n<inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"inf\" izz=\"1\"/></inertial></link>",
        5,
        "<inertia> attribute `iyz=\"inf\"`",
    );
    assert_err(
        "<link name=\"a\">{I}</link>\n<joint name=\"j\" type=\"revolute\"><parent link=\"base\"/><child link=\"a\"/>\n<axis xyz=\"0 0 nan\"/></joint>",
        6,
        "<axis> attribute `xyz=\"0 0 nan\"`",
    );
    assert_err(
        "<link name=\"a\">{I}</link><link name=\"b\">{I}</link>\n<joint name=\"j\" type=\"revolute\"><parent link=\"base\"/><child link=\"a\"/></joint>\n<joint name=\"k\" type=\"revolute\"><parent link=\"base\"/><child link=\"b\"/>\n<mimic joint=\"j\" multiplier=\"1e999\"/></joint>",
        7,
        "<mimic> attribute `multiplier=\"1e999\"`",
    );
}

#[test]
fn the_line_is_the_attribute_s_line() {
    assert_err(
        "<link name=\"a\">\n<inertial>\n<mass\nvalue=\"-2\"/></inertial></link>",
        7,
        "link `a`: the mass -2 is negative",
    );
}

#[test]
fn bad_inertias() {
    // Inertias that are not positive semi-definite are read as written: they are refused on
    // the merged moving bodies (`moved_bodies_need_physical_inertias`).
    assert_err(
        "<link name=\"a\"><inertial><mass value=\"1\"/>\n<inertia ixx=\"1\" ixy=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial></link>",
        5,
        "<inertia> has no `ixz` attribute",
    );
    assert_err(
        "<link name=\"a\">\n<inertial><mass value=\"1\"/></inertial></link>",
        5,
        "<inertial> of link `a` has no <inertia>",
    );
    assert_err(
        "<link name=\"a\">\n<inertial><inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial></link>",
        5,
        "<inertial> of link `a` has no <mass>",
    );
    assert_err(
        "<link name=\"a\"><inertial>\n<mass/><inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial></link>",
        5,
        "<mass> has no `value` attribute",
    );
    // Accepted: singular (a rod, a point mass), rounding just below zero, the triangle
    // inequality broken (PUMA 560's massless link 1), rotated.
    for ok in [
        r#"ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0""#,
        r#"ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="0""#,
        r#"ixx="1" ixy="1.0000001" ixz="0" iyy="1" iyz="0" izz="1""#,
        r#"ixx="0" ixy="0" ixz="2.40741e-35" iyy="0" iyz="0" izz="0""#,
        r#"ixx="0" ixy="0" ixz="0" iyy="0.35" iyz="0" izz="0""#,
        r#"ixx="2" ixy="-0.5" ixz="0.3" iyy="3" iyz="0.2" izz="4""#,
    ] {
        let text = doc(&format!(
            "<link name=\"a\"><inertial><origin rpy=\"0.3 0.2 0.1\"/><mass value=\"0\"/><inertia {ok}/></inertial></link>"
        ));
        assert!(read(&text, Span::call_site()).is_ok(), "{ok}");
    }
}

#[test]
fn names_and_structure() {
    assert_err("<link>\n</link>", 4, "<link> has no `name`");
    assert_err("<link name=\" \"/>", 4, "<link> has an empty `name`");
    assert_err(
        "<link name=\"a\"/>\n<link name=\"a\"/>",
        5,
        "link `a` is defined twice (first on line 4)",
    );
    assert_err(
        "<link name=\"base\"/>",
        4,
        "link `base` is defined twice (first on line 3)",
    );
    let j = |name: &str, ty: &str, parent: &str, child: &str| {
        format!(
            "<joint name=\"{name}\" type=\"{ty}\"><parent link=\"{parent}\"/><child link=\"{child}\"/></joint>"
        )
    };
    assert_err(
        &format!(
            "<link name=\"a\">{{I}}</link>\n{}\n<joint type=\"fixed\"/>",
            j("j", "fixed", "base", "a")
        ),
        6,
        "<joint> has no `name`",
    );
    assert_err(
        &format!(
            "<link name=\"a\">{{I}}</link><link name=\"b\">{{I}}</link>\n{}\n{}",
            j("j", "fixed", "base", "a"),
            j("j", "fixed", "a", "b")
        ),
        6,
        "joint `j` is defined twice (first on line 5)",
    );
    assert_err(
        &format!(
            "<link name=\"a\">{{I}}</link>\n{}",
            j("j", "fixed", "bsae", "a")
        ),
        5,
        "joint `j`: unknown parent link `bsae`",
    );
    assert_err(
        &format!(
            "<link name=\"a\">{{I}}</link>\n{}",
            j("j", "fixed", "base", "b")
        ),
        5,
        "joint `j`: unknown child link `b`",
    );
    assert_err(
        "<link name=\"a\">{I}</link>\n<joint name=\"j\" type=\"fixed\"><child link=\"a\"/></joint>",
        5,
        "joint `j` has no <parent>",
    );
    assert_err(
        "<link name=\"a\">{I}</link>\n<joint name=\"j\" type=\"fixed\"><parent link=\"base\"/>\n<child/></joint>",
        6,
        "<child> of joint `j` has no `link`",
    );
    assert_err(
        &format!(
            "<link name=\"a\">{{I}}</link>\n{}",
            j("j", "fixed", "a", "a")
        ),
        5,
        "joint `j` has link `a` as both its parent and its child",
    );
    assert_err(
        &format!(
            "<link name=\"a\">{{I}}</link>\n{}\n{}",
            j("j", "fixed", "base", "a"),
            j("k", "revolute", "base", "a")
        ),
        6,
        "link `a` is the child of two joints, `j` and `k`",
    );
    // A cycle away from the root: reported once, on its first joint, naming its joints.
    assert_err(
        &format!(
            "<link name=\"a\">{{I}}</link><link name=\"b\">{{I}}</link><link name=\"c\">{{I}}</link>\n{}\n{}\n{}",
            j("ab", "revolute", "a", "b"),
            j("bc", "revolute", "b", "c"),
            j("ca", "revolute", "c", "a")
        ),
        5,
        "the joints `ab`, `bc`, `ca` form a cycle",
    );
    let (line, m) = read_err("<robot name=\"r\">\n</robot>");
    assert_eq!((line, m.as_str()), (1, "the <robot> has no <link>"));
    let (line, m) = read_err("<?xml version=\"1.0\"?>\n<sdf/>");
    assert_eq!(
        (line, m.as_str()),
        (2, "the root element is <sdf>, not <robot>")
    );
}

#[test]
fn joint_types_and_axes() {
    let j = |ty: &str, axis: &str| {
        format!(
            "<link name=\"a\">{{I}}</link>\n<joint name=\"j\" type=\"{ty}\"><parent link=\"base\"/><child link=\"a\"/>\n{axis}</joint>"
        )
    };
    assert_err(
        &j("planar", ""),
        5,
        "joint `j` has type `planar`, which is not supported (only revolute, continuous, prismatic and fixed joints)",
    );
    assert_err(
        &j("floating", ""),
        5,
        "joint `j` has type `floating`, which is not read from the file: float its child link with `root: \"<child>\"; base: floating;`",
    );
    assert_err(
        &j("spherical", ""),
        5,
        "joint `j` has the unknown type `spherical`",
    );
    assert_err(
        "<link name=\"a\">{I}</link>\n<joint name=\"j\"><parent link=\"base\"/><child link=\"a\"/></joint>",
        5,
        "joint `j` has no `type`",
    );
    for ty in ["revolute", "continuous", "prismatic"] {
        assert_err(
            &j(ty, "<axis xyz=\"0 0 0\"/>"),
            6,
            "joint `j` has a zero axis",
        );
        assert_err(
            &j(ty, "<axis xyz=\"1e-300 0 0\"/>"),
            6,
            "joint `j` has a zero axis",
        );
    }
    // A fixed joint's axis means nothing.
    assert!(
        read(
            &doc(&j("fixed", "<axis xyz=\"0 0 0\"/>")),
            Span::call_site()
        )
        .is_ok()
    );
    let u = read(
        &doc(&j("revolute", "<axis xyz=\"0 3 4\"/>")),
        Span::call_site(),
    )
    .unwrap();
    assert_eq!(u.tree.joints[0].axis, [0.0, 0.6, 0.8]);
}

#[test]
fn mimic_errors() {
    let links = "<link name=\"a\">{I}</link><link name=\"b\">{I}</link><link name=\"c\">{I}</link>";
    let j = |name: &str, child: &str, mimic: &str| {
        format!(
            "<joint name=\"{name}\" type=\"revolute\"><parent link=\"base\"/><child link=\"{child}\"/>\n{mimic}</joint>"
        )
    };
    assert_err(
        &format!("{links}\n{}", j("ja", "a", "<mimic joint=\"ja\"/>")),
        6,
        "joint `ja` mimics itself",
    );
    assert_err(
        &format!("{links}\n{}", j("ja", "a", "<mimic multiplier=\"2\"/>")),
        6,
        "<mimic> of joint `ja` has no `joint`",
    );
    assert_err(
        &format!(
            "{links}\n{}\n{}\n{}",
            j("ja", "a", "<mimic joint=\"jb\"/>"),
            j("jb", "b", "<mimic joint=\"jc\"/>"),
            j("jc", "c", "<mimic joint=\"ja\"/>")
        ),
        6,
        "the <mimic> elements of joint `ja` and the joints it follows form a cycle",
    );
    // A chain is read (the macro rejects a mimic of a mimic, naming the file's line).
    let u = read(
        &doc(&format!(
            "{links}\n{}\n{}\n{}",
            j("ja", "a", ""),
            j(
                "jb",
                "b",
                "<mimic joint=\"ja\" multiplier=\"-2\" offset=\"0.5\"/>"
            ),
            j("jc", "c", "<mimic joint=\"jb\"/>")
        )),
        Span::call_site(),
    )
    .unwrap();
    let m = u.mimic[1].as_ref().unwrap();
    assert_eq!(
        (m.joint.as_str(), m.multiplier, m.offset, m.line),
        ("ja", -2.0, 0.5, 8)
    );
}

#[test]
fn xml_errors_carry_their_line() {
    let (line, m) = read_err("<robot>\n<link name=\"a\">\n<inertial>\n</link>\n</robot>");
    assert_eq!(line, 4);
    assert_eq!(
        m,
        "XML: closing tag </link> does not match <inertial> of line 3"
    );
    let (line, m) = read_err("<robot>\n<link name=\"a\" name=\"b\"/>\n</robot>");
    assert_eq!(
        (line, m.as_str()),
        (2, "XML: attribute `name` is written twice")
    );
    let (line, m) = read_err("<robot>\n<link name=\"a\">\n");
    assert_eq!(
        (line, m.as_str()),
        (2, "XML: element <link> is never closed")
    );
}

/// Through the whole macro: the message is `file:line: reason`, at the `urdf:` path.
#[test]
fn macro_errors_name_file_and_line() {
    let cases = [
        (
            "nan",
            "<link name=\"a\">\n<inertial><mass value=\"nan\"/></inertial></link>",
            5,
            "`nan` is not a finite number",
        ),
        (
            "xml",
            "<link name=\"a\">\n<inertial></link>",
            5,
            "XML: closing tag </link> does not match <inertial> of line 5",
        ),
        (
            "self-mimic",
            "<link name=\"a\">{I}</link>\n<joint name=\"j\" type=\"revolute\"><parent link=\"base\"/><child link=\"a\"/>\n<mimic joint=\"j\"/></joint>",
            6,
            "joint `j` mimics itself",
        ),
        (
            "unknown-mimic",
            "<link name=\"a\">{I}</link>\n<joint name=\"j\" type=\"revolute\"><parent link=\"base\"/><child link=\"a\"/>\n<mimic joint=\"nope\"/></joint>",
            6,
            "joint `j` mimics `nope`, which is not a movable joint of the kept tree",
        ),
        (
            "zero-mass-leaf",
            "<link name=\"a\"><inertial><mass value=\"0\"/><inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"0\"/></inertial></link>\n<joint name=\"j\" type=\"revolute\"><parent link=\"base\"/><child link=\"a\"/></joint>",
            4,
            "link `a` has zero mass and inertia (nor has any link fixed to it or moved after it), but joint `j` moves it",
        ),
    ];
    for (name, body, line, reason) in cases {
        let (out, path) = expand_file(name, &doc(body), quote!());
        let out = out.replace("\\\"", "\"");
        let want = format!("compile_error ! {{ \"{path}:{line}: ");
        assert!(out.contains(&want), "{name}: expected `{want}` in {out}");
        assert!(out.contains(reason), "{name}: expected `{reason}` in {out}");
    }
    // Several roots: the macro asks for one.
    let (out, _) = expand_file("roots", &doc("<link name=\"a\">{I}</link>"), quote!());
    assert!(out.contains("has several root links (base, a)"), "{out}");
}

/// Zero-mass links merged by fixed joints: no division by the zero mass, no NaN.
#[test]
fn zero_mass_links_merge() {
    let zero = r#"<inertial><mass value="0"/><origin xyz="0.1 0.2 0.3"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>"#;
    let thin = r#"<inertial><mass value="0"/><origin xyz="0.1 0 0" rpy="1.5707963267948966 0 0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0.35" iyz="0" izz="0"/></inertial>"#;
    let fixed = |name: &str, parent: &str, child: &str| {
        format!(
            "<joint name=\"{name}\" type=\"fixed\"><origin xyz=\"0 0 0.1\" rpy=\"0 0 0.5\"/><parent link=\"{parent}\"/><child link=\"{child}\"/></joint>"
        )
    };
    let rev = |name: &str, parent: &str, child: &str| {
        format!(
            "<joint name=\"{name}\" type=\"revolute\"><axis xyz=\"0 0 1\"/><parent link=\"{parent}\"/><child link=\"{child}\"/></joint>"
        )
    };
    // world (massless) –fixed– base; v1 –fixed– v2 (both zero) between two joints; t1 –fixed–
    // t2 (zero mass, rotational inertia only); arm –fixed– tool –fixed– tcp (zero) at the tip.
    let body = [
        format!("<link name=\"world\">{zero}</link>"),
        format!("<link name=\"v1\">{zero}</link><link name=\"v2\">{zero}</link>"),
        format!("<link name=\"t1\">{thin}</link><link name=\"t2\">{thin}</link>"),
        format!("<link name=\"arm\">{INERTIAL}</link><link name=\"tool\">{zero}</link><link name=\"tcp\">{zero}</link>"),
        fixed("world_joint", "world", "base"),
        rev("j1", "base", "v1"),
        fixed("f1", "v1", "v2"),
        rev("j2", "v2", "t1"),
        fixed("f2", "t1", "t2"),
        rev("j3", "t2", "arm"),
        fixed("f3", "arm", "tool"),
        fixed("f4", "tool", "tcp"),
    ]
    .join("\n");
    let text = doc(&body).replace(
        "<link name=\"base\"/>",
        &format!("<link name=\"base\">{zero}</link>"),
    );
    let u = read(&text, Span::call_site()).unwrap();
    let mut tree = u.tree;
    let world = tree.links.iter().position(|l| l.name == "world").unwrap();
    tree.joints.insert(
        0,
        model::RawJoint {
            name: "<ground>".into(),
            kind: model::RawKind::Fixed,
            parent: None,
            child: world,
            placement: model::Placement::IDENTITY,
            axis: [1.0, 0.0, 0.0],
        },
    );
    let uses = vec![Use::Coordinate; tree.joints.len()];
    let Ok((bodies, _, _, _)) = model::resolve(&tree, &uses) else {
        panic!("resolves")
    };
    let names: Vec<&str> = bodies.iter().map(|b| b.name.as_str()).collect();
    assert_eq!(names, ["v1", "t1", "arm"]);
    // v1 + v2: no part at all (merged mass zero, nothing to average).
    assert!(bodies[0].parts.is_empty());
    // t1 + t2: one massless part with the sum of their rotated inertias.
    let [part] = bodies[1].parts.as_slice() else {
        panic!("{:?}", bodies[1].parts)
    };
    assert_eq!(part.inertial.mass.number(), Some(0.0));
    let i = part
        .inertial
        .inertia
        .clone()
        .map(|r| r.map(|v| v.number().unwrap()));
    assert!(i.iter().flatten().all(|x| x.is_finite()), "{i:?}");
    // rpy = (π/2, 0, 0) turns iyy into izz; f2 turns t2 by 0.5 rad about z, which keeps izz.
    assert!((i[2][2] - 0.7).abs() < 1e-12, "{i:?}");
    assert!(i[0][0].abs() < 1e-12 && i[1][1].abs() < 1e-12, "{i:?}");
    // arm + tool + tcp: the massless parts are left out.
    assert_eq!(bodies[2].parts.len(), 1);
    assert_eq!(bodies[2].parts[0].inertial.mass.number(), Some(1.0));

    // The whole macro (this panicked on `Σ m = 0` before): no error, no non-finite constant.
    let (out, _) = expand_file("zero-mass", &text, quote!(root: "world";));
    assert!(!out.contains("compile_error"), "{out}");
    for bad in ["NaN", "inf"] {
        assert!(!out.contains(bad), "`{bad}` in the expansion");
    }
}

/// Bad files of every kind never panic (each is an error or a mechanism).
#[test]
fn garbage_never_panics() {
    let inputs = [
        String::new(),
        "<robot".to_string(),
        "<robot>".to_string(),
        "<robot></robot>".to_string(),
        "\u{feff}<robot><link name='a'/></robot>".to_string(),
        doc("<joint name=\"j\" type=\"revolute\"/>"),
        doc("<link name=\"a\"><inertial/></link>"),
        doc("<link name=\"a\"><inertial><mass value=\"1 2\"/></inertial></link>"),
        doc(
            "<link name=\"a\">{I}</link><joint name=\"j\" type=\"revolute\"><parent link=\"base\"/><child link=\"a\"/><axis/></joint>",
        ),
        doc(
            "<link name=\"é\">{I}</link><joint name=\"ß\" type=\"continuous\"><parent link=\"base\"/><child link=\"é\"/><axis xyz=\"1e-11 0 0\"/></joint>",
        ),
    ];
    for (k, text) in inputs.iter().enumerate() {
        let _ = read(text, Span::call_site());
        let (out, _) = expand_file(&format!("garbage-{k}"), text, quote!());
        assert!(!out.is_empty());
    }
}

/// A non-positive-semi-definite inertia is an error on a body a joint moves, and accepted on a
/// link fixed to the base (published files such as TIAGo's carry such links).
#[test]
fn moved_bodies_need_physical_inertias() {
    let bad = r#"<inertial><mass value="1"/><inertia ixx="1" ixy="2" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>"#;
    let moved = format!(
        "<link name=\"a\">{bad}</link>\n<joint name=\"j\" type=\"revolute\"><parent link=\"base\"/><child link=\"a\"/><axis xyz=\"0 0 1\"/></joint>"
    );
    let (out, _) = expand_file("psd-moved", &doc(&moved), quote!());
    assert!(
        out.contains(
            "the body moved with link `a` has an inertia that is not positive semi-definite"
        ),
        "{out}"
    );
    let fixed = format!(
        "<link name=\"antenna\">{bad}</link>\n<joint name=\"w\" type=\"fixed\"><parent link=\"base\"/><child link=\"antenna\"/></joint>\n<link name=\"a\">{{I}}</link>\n<joint name=\"j\" type=\"revolute\"><parent link=\"base\"/><child link=\"a\"/><axis xyz=\"0 0 1\"/></joint>"
    );
    let (out, _) = expand_file("psd-fixed", &doc(&fixed), quote!());
    assert!(!out.contains("compile_error"), "{out}");
}
