//! Unit tests of the spatial front end on `proc_macro2` tokens.

use quote::quote;

#[test]
fn dispatch_rule() {
    assert!(super::is_spatial(
        &quote! { pub struct A; spatial; link a {} }
    ));
    assert!(super::is_spatial(&quote! { /// doc
    pub struct A; /// doc
    urdf: "x.urdf"; }));
    assert!(!super::is_spatial(&quote! { pub struct A; param g = 0.0; }));
    assert!(!super::is_spatial(
        &quote! { pub struct A; link spatial {} }
    ));
    // Items in any order: `spatial;` need not come first.
    assert!(super::is_spatial(
        &quote! { pub struct A; param g = 9.81; #[doc = "x"] spatial; }
    ));
    assert!(super::is_spatial(
        &quote! { pub struct A; link a { mass: 1.0 } urdf: "x.urdf"; }
    ));
    // A value that happens to be named `spatial` is not the item.
    assert!(!super::is_spatial(
        &quote! { pub struct A; param x = spatial; }
    ));
}

fn errors(out: proc_macro2::TokenStream) -> Vec<String> {
    let text = out.to_string();
    text.split("compile_error ! {")
        .skip(1)
        .map(|s| s[..s.find('}').unwrap_or(s.len())].trim().to_string())
        .collect()
}

#[test]
fn front_end_shares_the_planar_quality() {
    // Recovery after a syntax error: both broken items are reported, and the unknown link
    // `b` of the later joint is not (the broken item may have declared it).
    let e = errors(super::expand(quote! {
        pub struct A;
        #[cogdyn(max_statements = 100)]
        spatial;
        link a { mass: 1.0, inertia: [1.0, 1.0, 1.0] cog: [0.0, 0.0, 0.0] }
        link b { mass 1.0 }
        joint j: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0] }
        joint k: revolute { parent: a, child: b, axis: [0.0, 0.0, 1.0] }
    }));
    assert_eq!(e.len(), 2, "{e:?}");
    // Did you mean, functions in values, finiteness at the token.
    let e = errors(super::expand(quote! {
        pub struct A;
        param g = 9.81;
        spatial;
        gravity: [0.0, 0.0, -gg];
        link head { mass: 1.0 / 0.0, inertia: [sqrt(4.0), 1.0, cos(PI)], cog: [0.0, 0.0, 0.0] }
        joint j: revolute { parent: ground, child: haed, axis: [0.0, 0.0, 1.0] }
    }));
    assert!(
        e.iter()
            .any(|m| m.contains("unknown parameter `gg`; did you mean `g`?")),
        "{e:?}"
    );
    assert!(
        e.iter()
            .any(|m| m.contains("value is not finite: it is inf")),
        "{e:?}"
    );
    assert!(
        e.iter()
            .any(|m| m.contains("unknown link `haed`; did you mean `head`?")),
        "{e:?}"
    );
    assert!(
        e.iter().any(|m| m.contains("principal moments")),
        "cos(PI) = -1: {e:?}"
    );
    // Reserved field names and a doubled `spatial;`.
    let e = errors(super::expand(quote! {
        pub struct A;
        spatial;
        spatial;
        param loop_options = 1.0;
        link a { mass: 1.0, inertia: [1.0, 1.0, 1.0] }
        joint j: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0] }
    }));
    assert!(
        e.iter().any(|m| m.contains("`spatial;` is given twice")),
        "{e:?}"
    );
    assert!(
        e.iter().any(|m| m.contains("`loop_options` is a field")),
        "{e:?}"
    );
}

#[test]
fn options_attribute_splits_spatial_kernels() {
    let def = |n: usize| {
        let n = proc_macro2::Literal::usize_unsuffixed(n);
        super::expand(quote! {
            #[cogdyn(max_statements = #n)]
            pub struct A;
            spatial;
            link a { mass: 1.0, inertia: [1.0, 1.0, 1.0], cog: [0.1, 0.2, 0.3] }
            link b { mass: 1.0, inertia: [1.0, 2.0, 3.0], cog: [0.1, 0.2, 0.3] }
            joint ja: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0] }
            joint jb: revolute { parent: a, child: b, xyz: [0.3, 0.0, 0.0], axis: [0.0, 1.0, 0.0] }
        })
        .to_string()
    };
    let (small, big) = (def(10), def(10_000));
    assert!(!small.contains("compile_error") && !big.contains("compile_error"));
    // Split kernels call generated helpers `__<kernel>_<k>`; unsplit ones have none.
    assert!(
        small.contains("fn __inverse_dynamics"),
        "no helper at 10 statements"
    );
    assert!(!big.contains("fn __inverse_dynamics"));
    // The option is consumed, not forwarded to the struct.
    assert!(!small.contains("cogdyn ("));
}

/// A two-link spatial arm, as the tests in `tests/` write it.
fn arm() -> proc_macro2::TokenStream {
    quote! {
        pub struct Arm;
        spatial;
        // Gravity may refer to a parameter declared after it.
        gravity: [0.0, 0.0, -g];
        param g = 9.81;
        link l1 { mass: 1.0, inertia: [0.01, 0.02, 0.03], cog: [0.1, 0.0, 0.0] }
        link l2 { mass: 0.5, inertia: [0.01, 0.0, 0.0, 0.01, 0.0, 0.02], cog: [0.0, 0.1, 0.0] }
        joint j1: revolute { parent: ground, child: l1, axis: [0.0, 0.0, 1.0] }
        joint j2: revolute { parent: l1, child: l2, xyz: [0.2, 0.0, 0.0], rpy: [PI / 2.0, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
        frame tip { link: l2, xyz: [0.0, 0.2, 0.0] }
    }
}

#[test]
fn dump_spatial_arm() {
    let out = super::expand(arm());
    let text = out.to_string();
    assert!(!text.contains("compile_error"), "{text}");
    if let Ok(path) = std::env::var("COGDYN_SPATIAL_DUMP") {
        std::fs::write(path, text).unwrap();
    }
}

/// Expansion time of the Panda import (as `examples/panda_tracking.rs` writes it); with
/// `COGDYN_SPATIAL_DUMP=path` also writes the expansion. `cargo test --release -p
/// cogdyn-macros panda_expansion -- --ignored --nocapture`.
#[test]
#[ignore]
fn panda_expansion() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/panda.urdf");
    let input = quote! {
        pub struct Panda;
        urdf: #path;
        root: "panda_link0";
        lock: { panda_finger_joint1: 0.0, panda_finger_joint2: 0.0 };
        frames: [panda_hand_tcp];
        param g = 9.81;
        gravity: [0.0, 0.0, -g];
    };
    let start = std::time::Instant::now();
    let out = super::expand(input);
    let dt = start.elapsed();
    let text = out.to_string();
    assert!(!text.contains("compile_error"), "{text}");
    println!("expansion: {dt:?}, {} bytes of tokens", text.len());
    if let Ok(dump) = std::env::var("COGDYN_SPATIAL_DUMP") {
        std::fs::write(dump, text).unwrap();
    }
}

/// The composite-inertia `H` equals the column-by-column backward sum, numerically.
#[test]
fn mass_matrix_forms_agree() {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../models/panda.urdf"))
            .unwrap();
    let u = super::urdf::read(&text, proc_macro2::Span::call_site()).unwrap();
    let mut tree = u.tree;
    tree.joints.insert(
        0,
        super::model::RawJoint {
            name: "<ground>".into(),
            kind: super::model::RawKind::Fixed,
            parent: None,
            child: 0,
            placement: super::model::Placement::IDENTITY,
            axis: [1.0, 0.0, 0.0],
        },
    );
    let uses: Vec<super::model::Use> = tree
        .joints
        .iter()
        .map(|j| {
            if j.name.contains("finger") {
                super::model::Use::Locked(0.01)
            } else {
                super::model::Use::Coordinate
            }
        })
        .collect();
    let Ok((bodies, joints, frames, coordinates)) = super::model::resolve(&tree, &uses) else {
        panic!("resolves")
    };
    let m = super::model::Mechanism {
        attrs: Default::default(),
        max_statements: crate::frontend::options::DEFAULT_MAX_STATEMENTS,
        derivatives: true,
        runtime_inertia: false,
        vis: Default::default(),
        name: "P".into(),
        name_span: proc_macro2::Span::call_site(),
        params: Vec::new(),
        gravity: [0.0, 0.0, -9.81].map(super::model::Value::Lit),
        bodies,
        joints,
        frames,
        coordinates,
        source_file: None,
        provenance: Vec::new(),
        loops: Vec::new(),
        active: Vec::new(),
        independent: Vec::new(),
    };
    let mut s = super::kin::Symbolic::build(&m);
    let a = s.mass_matrix_upper();
    let mut b = s.mass_matrix_upper_by_columns();
    b.sort_by_key(|&((k, l), _)| (k, l));
    assert_eq!(a.len(), 28);
    let values: Vec<_> = s
        .coords
        .iter()
        .enumerate()
        .map(|(k, c)| (c.q, 0.3 + 0.7 * k as f64))
        .collect();
    for (((ka, la), ea), ((kb, lb), eb)) in a.iter().zip(&b) {
        assert_eq!((ka, la), (kb, lb));
        let (x, y) = (s.g.eval(*ea, &values), s.g.eval(*eb, &values));
        assert!(
            (x - y).abs() < 1e-12 * y.abs().max(1.0),
            "H{ka}{la}: {x} vs {y}"
        );
    }
}

#[test]
fn loop_axis_perpendiculars_are_orthonormal() {
    for a in [
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 0.0],
        [0.0, 0.6, 0.8],
        [0.48, -0.6, 0.64],
    ] {
        let [e1, e2] = super::kin::perpendiculars(a);
        let dot = |u: [f64; 3], v: [f64; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
        for (u, v, want) in [
            (e1, e1, 1.0),
            (e2, e2, 1.0),
            (e1, e2, 0.0),
            (e1, a, 0.0),
            (e2, a, 0.0),
        ] {
            assert!((dot(u, v) - want).abs() < 1e-15, "{a:?}");
        }
    }
    // Coordinate axes give exact coordinate axes (short generated code).
    let [e1, e2] = super::kin::perpendiculars([0.0, 0.0, 1.0]);
    assert!(e1.iter().chain(&e2).all(|x| [0.0, 1.0, -1.0].contains(x)));
}

/// A parallel-axis loop keeps only the in-plane point rows; a skew one keeps all five.
#[test]
fn identically_vanishing_loop_rows_are_dropped() {
    let def = |axis_b: f64| {
        // Unsuffixed: the value language refuses `0.5f64` (values are plain numbers).
        let ax = [0.0, axis_b, 1.0].map(proc_macro2::Literal::f64_unsuffixed);
        let out = super::expand(quote! {
            pub struct L;
            spatial;
            link a { mass: 1.0, inertia: [0.01, 0.01, 0.01], cog: [0.1, 0.0, 0.0] }
            link b { mass: 1.0, inertia: [0.01, 0.01, 0.01], cog: [0.1, 0.0, 0.0] }
            link c { mass: 1.0, inertia: [0.01, 0.01, 0.01], cog: [0.1, 0.0, 0.0] }
            joint ja: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0], active }
            joint jb: revolute { parent: a, child: b, xyz: [0.2, 0.0, 0.0], axis: [#(#ax),*] }
            joint jc: revolute { parent: ground, child: c, xyz: [0.2, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
            loop close: revolute { parent: b, child: c, xyz: [0.2, 0.0, 0.0], child_xyz: [0.2, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
        });
        out.to_string()
    };
    let planar = def(0.0);
    assert!(!planar.contains("compile_error"));
    assert!(
        planar.contains(
            "LOOP_ROWS : [& 'static str ; 2usize] = [\"close: x gap\" , \"close: y gap\"]"
        )
    );
    let skew = def(0.5);
    assert!(skew.contains("compile_error"));
    assert!(skew.contains("3 tree coordinates − 5 loop constraint rows"));
}

/// The structured `Φ_θ` and `(d/dt Φ_θ) θ̇` of the loop rows equal scalar differentiation of
/// the rows, for a revolute, a spherical, a prismatic and a fixed closure of a skew spatial
/// loop.
#[test]
fn loop_derivatives_match_scalar_differentiation() {
    for (name, rows) in [
        ("revolute", 5),
        ("spherical", 3),
        ("prismatic", 5),
        ("fixed", 6),
    ] {
        let kind: proc_macro2::TokenStream = name.parse().unwrap();
        let axis = match name {
            "revolute" => {
                quote!(rpy: [0.3, -0.2, 0.5], axis: [0.0, 0.6, 0.8], child_axis: [0.48, 0.6, 0.64])
            }
            "prismatic" => {
                quote!(rpy: [0.3, -0.2, 0.5], axis: [0.0, 0.6, 0.8], child_rpy: [-0.4, 0.1, 0.7])
            }
            "fixed" => quote!(rpy: [0.3, -0.2, 0.5], child_rpy: [-0.4, 0.1, 0.7]),
            _ => quote!(rpy: [0.3, -0.2, 0.5]),
        };
        let input = quote! {
            pub struct L;
            spatial;
            link crank { mass: 0.8, inertia: [0.001, 0.002, 0.0025], cog: [0.075, 0.0, 0.0] }
            link bx { mass: 0.02, inertia: [1e-6, 1e-6, 1e-6] }
            link coupler { mass: 1.1, inertia: [0.0005, 0.008, 0.0082], cog: [0.15, 0.0, 0.0] }
            link rocker { mass: 0.6, inertia: [0.002, 0.0021, 0.0003], cog: [0.0, 0.0, 0.05] }
            link fork { mass: 0.3, inertia: [0.0009, 0.001, 0.0001], cog: [0.0, 0.0, 0.15] }
            joint A: revolute { parent: ground, child: crank, axis: [0.0, 0.0, 1.0], active }
            joint Bx: revolute { parent: crank, child: bx, xyz: [0.15, 0.0, 0.0], rpy: [0.1, 0.2, 0.3], axis: [1.0, 0.0, 0.0], active }
            joint By: prismatic { parent: bx, child: coupler, axis: [0.0, 1.0, 0.2], active }
            joint D: revolute { parent: ground, child: rocker, xyz: [0.45, 0.0, -0.2], axis: [0.0, 1.0, 0.3], active }
            joint E: revolute { parent: rocker, child: fork, axis: [0.0, 0.0, 1.0], active }
            loop C: #kind { parent: coupler, child: fork, xyz: [0.3, 0.0, 0.0], child_xyz: [0.0, 0.1, 0.2], #axis }
        };
        let parsed: super::parse::Input = syn::parse2(input).unwrap();
        let m = super::build::build(&parsed).unwrap_or_else(|e| panic!("{e}"));
        let mut s = super::kin::Symbolic::build(&m);
        let ls = s.loops(&m.loops, &[]);
        assert_eq!(ls.rows.len(), rows, "{name}");
        let chain: Vec<_> = s.coords.iter().map(|c| (c.q, c.qd)).collect();
        let mut values = Vec::new();
        for (k, c) in s.coords.iter().enumerate() {
            values.push((c.q, 0.3 + 0.41 * k as f64));
            values.push((c.qd, -0.7 + 0.53 * k as f64));
        }
        for (r, (label, row)) in ls.rows.iter().enumerate() {
            let mut terms = Vec::new();
            for (k, c) in s.coords.clone().iter().enumerate() {
                let d = s.g.diff(*row, c.q);
                let (x, y) = (s.g.eval(d, &values), s.g.eval(ls.jac[r][k], &values));
                assert!((x - y).abs() < 1e-12, "{label}, ∂/∂θ{}: {x} vs {y}", k + 1);
                terms.push(s.g.mul(d, c.qd));
            }
            let v = s.g.sum(&terms);
            let b = s.g.time_derivative(v, &chain);
            let (x, y) = (s.g.eval(b, &values), s.g.eval(ls.bias[r], &values));
            assert!((x - y).abs() < 1e-12, "{label}, bias: {x} vs {y}");
        }
    }
}

#[test]
fn inertias_must_be_physical() {
    let check = |inertia: proc_macro2::TokenStream| {
        errors(super::expand(quote! {
            pub struct A;
            spatial;
            link a { mass: 1.0, inertia: #inertia }
            joint j: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0] }
        }))
    };
    assert!(check(quote!([1.0, 1.0, 1.0])).is_empty());
    // A thin rod along z: I1 + I2 = I3 exactly is allowed (a planar lamina), 1, 1, 5 is not.
    assert!(check(quote!([1.0, 1.0, 2.0])).is_empty());
    let e = check(quote!([1.0, 1.0, 5.0]));
    assert!(e.iter().any(|m| m.contains("triangle inequality")), "{e:?}");
    // Off-diagonal terms: [[2, 1.5, 0], [1.5, 2, 0], [0, 0, 1]] has moments 0.5, 3.5, 1.
    let e = check(quote!([2.0, 1.5, 0.0, 2.0, 0.0, 1.0]));
    assert!(e.iter().any(|m| m.contains("triangle inequality")), "{e:?}");
    // ... and [[2, 2.5, 0], [2.5, 2, 0], [0, 0, 1]] is indefinite.
    let e = check(quote!([2.0, 2.5, 0.0, 2.0, 0.0, 1.0]));
    assert!(
        e.iter().any(|m| m.contains("not positive definite")),
        "{e:?}"
    );
}

/// The link-frame recursions (`τ`, `H`) equal the world-frame forms `Σ G_iᵀ F_i` and
/// `Σ G_iᵀ M_i G_i`, numerically, on a branched tree with every kind of axis: ±x, ±y, −z, a
/// skew axis, prismatic joints along skew and coordinate axes, rotated joint frames, off-axis
/// COGs, full inertias, a parametric mass, gravity, and external wrenches on every body; also a
/// prismatic root, two prismatic joints in a row, and −x and +z revolute joints.
#[test]
fn link_frame_recursions_equal_the_world_forms() {
    let input = quote! {
        pub struct T;
        spatial;
        param m2 = 1.3;
        gravity: [0.3, -1.2, -9.81];
        link a { mass: 2.0, inertia: [0.02, 0.001, -0.002, 0.03, 0.0015, 0.025], cog: [0.1, 0.02, -0.03] }
        link b { mass: m2, inertia: [0.01, 0.012, 0.015], cog: [0.0, 0.2, 0.05] }
        link c { mass: 0.7, inertia: [0.003, 0.0002, 0.0001, 0.004, -0.0003, 0.005], cog: [0.05, -0.01, 0.1] }
        link d { mass: 0.4, inertia: [0.001, 0.002, 0.0025], cog: [0.0, 0.0, 0.07] }
        link e { mass: 0.9, inertia: [0.004, 0.005, 0.006], cog: [0.02, 0.03, 0.04] }
        link f { mass: 0.3, inertia: [0.0005, 0.0007, 0.0009], cog: [-0.01, 0.02, 0.0] }
        link h { mass: 0.5, inertia: [0.001, 0.0015, 0.002], cog: [0.03, 0.0, -0.02] }
        joint ja: revolute { parent: ground, child: a, xyz: [0.1, -0.2, 0.3], rpy: [0.2, -0.1, 0.4], axis: [0.0, -1.0, 0.0] }
        joint jb: prismatic { parent: a, child: b, xyz: [0.3, 0.0, 0.1], rpy: [PI / 2.0, 0.0, 0.0], axis: [0.36, 0.48, 0.8] }
        joint jc: revolute { parent: b, child: c, xyz: [0.0, 0.25, 0.0], rpy: [0.0, PI / 2.0, 0.3], axis: [1.0, 0.0, 0.0] }
        joint jd: revolute { parent: c, child: d, xyz: [0.1, 0.1, 0.0], axis: [0.0, 0.6, 0.8] }
        joint je: prismatic { parent: a, child: e, xyz: [-0.1, 0.2, 0.0], rpy: [0.0, 0.0, -PI / 2.0], axis: [-1.0, 0.0, 0.0] }
        joint jf: revolute { parent: e, child: f, xyz: [0.0, 0.0, 0.2], axis: [0.0, 0.0, -1.0] }
        joint jh: revolute { parent: ground, child: h, xyz: [0.5, 0.0, 0.0], axis: [0.0, 1.0, 0.0] }
        // A prismatic root, two prismatic joints in a row, a −x and a +z revolute joint.
        link p { mass: 0.6, inertia: [0.002, 0.0001, 0.0002, 0.003, -0.0001, 0.0025], cog: [0.01, -0.02, 0.03] }
        link p2 { mass: 0.35, inertia: [0.001, 0.0012, 0.0014], cog: [0.0, 0.03, 0.01] }
        link rx { mass: 0.45, inertia: [0.0011, 0.0013, 0.0009], cog: [0.04, 0.0, 0.02] }
        link rz { mass: 0.25, inertia: [0.0004, 0.0005, 0.0006], cog: [0.0, 0.05, 0.0] }
        joint jp: prismatic { parent: ground, child: p, xyz: [-0.3, 0.1, 0.2], rpy: [0.3, 0.2, 0.1], axis: [0.0, 0.0, 1.0] }
        joint jp2: prismatic { parent: p, child: p2, xyz: [0.05, 0.0, 0.1], axis: [0.6, 0.0, 0.8] }
        joint jrx: revolute { parent: p2, child: rx, xyz: [0.1, 0.0, 0.0], rpy: [0.0, 0.4, 0.0], axis: [-1.0, 0.0, 0.0] }
        joint jrz: revolute { parent: rx, child: rz, xyz: [0.0, 0.1, 0.05], axis: [0.0, 0.0, 1.0] }
    };
    let parsed: super::parse::Input = syn::parse2(input).unwrap();
    let m = super::build::build(&parsed).unwrap_or_else(|e| panic!("{e}"));
    let mut s = super::kin::Symbolic::build(&m);
    let nb = s.bodies.len();
    let ext = wrench_symbols(&mut s);
    let mut values = vec![(s.params[0], 1.3)];
    push_test_values(&s, &ext, &mut values);
    let cases = [
        (true, true, true, true),
        (true, true, true, false),
        (true, false, true, false),
        (false, false, true, false),
        (true, false, false, false),
        (false, true, false, false),
        (true, false, false, true),
        (false, false, true, true),
    ];
    let a = assert_link_frame_equals_world(&mut s, &values, &ext, &cases);
    // In link frames the root joints' coordinates never enter `H`.
    let roots: Vec<_> = (0..nb)
        .filter(|&k| s.parent[k].is_none())
        .map(|k| s.coords[s.coord_of[k]].q)
        .collect();
    assert_eq!(roots.len(), 3);
    for (_, e) in &a {
        assert!(s.g.free_vars(*e).iter().all(|v| !roots.contains(v)));
    }
}

#[test]
fn floating_base_recursions_equal_the_world_forms() {
    // A free-flyer root with a revolute, a prismatic (skew axis) and a branched revolute child,
    // gravity off any axis, external wrenches on every body including the base.
    let input = quote! {
        pub struct T;
        spatial;
        gravity: [0.3, -1.2, -9.81];
        link torso { mass: 3.0, inertia: [0.05, 0.002, -0.003, 0.06, 0.001, 0.04], cog: [0.02, -0.01, 0.05] }
        link arm { mass: 0.8, inertia: [0.004, 0.005, 0.002], cog: [0.0, 0.1, 0.02] }
        link slide { mass: 0.4, inertia: [0.001, 0.0002, 0.0, 0.0012, 0.0, 0.0009], cog: [0.03, 0.0, 0.01] }
        link leg { mass: 1.1, inertia: [0.006, 0.007, 0.003], cog: [0.0, 0.0, -0.15] }
        joint root: free { child: torso }
        joint shoulder: revolute { parent: torso, child: arm, xyz: [0.1, 0.2, 0.3], rpy: [0.2, -0.1, 0.4], axis: [1.0, 0.0, 0.0] }
        joint extend: prismatic { parent: arm, child: slide, xyz: [0.0, 0.2, 0.0], axis: [0.36, 0.48, 0.8] }
        joint hip: revolute { parent: torso, child: leg, xyz: [0.0, -0.1, -0.2], rpy: [0.0, PI / 2.0, 0.0], axis: [0.0, 0.6, 0.8] }
    };
    let parsed: super::parse::Input = syn::parse2(input).unwrap();
    let m = super::build::build(&parsed).unwrap_or_else(|e| panic!("{e}"));
    assert!(m.floating());
    assert_eq!((m.nq(), m.nv()), (10, 9));
    let mut s = super::kin::Symbolic::build(&m);
    let ext = wrench_symbols(&mut s);
    let b = s.base.clone().unwrap();
    // A unit quaternion, a position, a base twist and its rate.
    let quat = {
        let v = [0.3f64, -0.5, 0.2, 0.79];
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        v.map(|x| x / norm)
    };
    let mut values = Vec::new();
    for k in 0..3 {
        values.push((b.pos[k], 0.4 - 0.3 * k as f64));
        values.push((b.lin[k], 0.7 - 0.5 * k as f64));
        values.push((b.ang[k], -0.4 + 0.45 * k as f64));
        values.push((b.lin_dot[k], 1.1 - 0.8 * k as f64));
        values.push((b.ang_dot[k], -0.9 + 0.6 * k as f64));
    }
    values.extend(b.quat.iter().copied().zip(quat));
    push_test_values(&s, &ext, &mut values);
    let cases = [
        (true, true, true, true),
        (true, false, true, false),
        (false, false, true, false),
        (true, false, false, false),
        (false, true, false, true),
    ];
    let a = assert_link_frame_equals_world(&mut s, &values, &ext, &cases);
    assert_eq!(s.rnea(true, true, true, &[]).len(), 9);
    // In link frames the base pose never enters `H` (only gravity sees the quaternion).
    let pose: Vec<_> = b.pos.iter().chain(&b.quat).copied().collect();
    for (_, e) in &a {
        assert!(s.g.free_vars(*e).iter().all(|v| !pose.contains(v)));
    }
}

#[test]
fn spherical_recursions_equal_the_world_forms() {
    // Spherical joints below a free-flyer and below a revolute joint (a fixed-base branch is
    // checked through the same recursions), a prismatic child under a ball joint, external
    // wrenches on every body.
    for floating in [true, false] {
        let root = if floating {
            quote!(joint root: free { child: torso })
        } else {
            quote!(joint root: revolute { parent: ground, child: torso, xyz: [0.0, 0.0, 0.5], axis: [0.0, 0.6, 0.8] })
        };
        let input = quote! {
            pub struct T;
            spatial;
            gravity: [0.3, -1.2, -9.81];
            link torso { mass: 3.0, inertia: [0.05, 0.002, -0.003, 0.06, 0.001, 0.04], cog: [0.02, -0.01, 0.05] }
            link arm { mass: 0.8, inertia: [0.004, 0.0003, 0.0001, 0.005, -0.0002, 0.002], cog: [0.0, 0.1, 0.02] }
            link slide { mass: 0.4, inertia: [0.001, 0.0002, 0.0, 0.0012, 0.0, 0.0009], cog: [0.03, 0.0, 0.01] }
            link leg { mass: 1.1, inertia: [0.006, 0.007, 0.003], cog: [0.0, 0.0, -0.15] }
            #root
            joint shoulder: spherical { parent: torso, child: arm, xyz: [0.1, 0.2, 0.3], rpy: [0.2, -0.1, 0.4] }
            joint extend: prismatic { parent: arm, child: slide, xyz: [0.0, 0.2, 0.0], axis: [0.36, 0.48, 0.8] }
            joint hip: spherical { parent: torso, child: leg, xyz: [0.0, -0.1, -0.2], rpy: [0.0, PI / 2.0, 0.0] }
        };
        let parsed: super::parse::Input = syn::parse2(input).unwrap();
        let m = super::build::build(&parsed).unwrap_or_else(|e| panic!("{e}"));
        let (nq, nv) = if floating { (16, 13) } else { (10, 8) };
        assert_eq!((m.nq(), m.nv()), (nq, nv));
        let mut s = super::kin::Symbolic::build(&m);
        let ext = wrench_symbols(&mut s);
        let mut values = Vec::new();
        let unit = |v: [f64; 4]| {
            let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            v.map(|x| x / norm)
        };
        if let Some(b) = s.base.clone() {
            for k in 0..3 {
                values.push((b.pos[k], 0.4 - 0.3 * k as f64));
                values.push((b.lin[k], 0.7 - 0.5 * k as f64));
                values.push((b.ang[k], -0.4 + 0.45 * k as f64));
                values.push((b.lin_dot[k], 1.1 - 0.8 * k as f64));
                values.push((b.ang_dot[k], -0.9 + 0.6 * k as f64));
            }
            values.extend(b.quat.iter().copied().zip(unit([0.3, -0.5, 0.2, 0.79])));
        }
        for (n, sp) in s.sph.iter().flatten().enumerate() {
            let f = n as f64;
            values.extend(
                sp.quat
                    .iter()
                    .copied()
                    .zip(unit([-0.2 + f, 0.6, 0.1 - f, 0.7])),
            );
            for k in 0..3 {
                values.push((sp.w[k], 0.5 - 0.4 * k as f64 + f));
                values.push((sp.w_dot[k], -0.7 + 0.5 * k as f64 - f));
            }
        }
        push_test_values(&s, &ext, &mut values);
        let cases = [
            (true, true, true, true),
            (true, false, true, false),
            (false, false, true, false),
            (true, false, false, false),
            (false, true, false, true),
        ];
        assert_link_frame_equals_world(&mut s, &values, &ext, &cases);
        assert_eq!(s.rnea(true, true, true, &[]).len(), nv);
    }
}

type Wrenches = Vec<(super::kin::V3, super::kin::V3)>;

/// External wrenches as symbols: force and moment (world frame, about each body origin).
fn wrench_symbols(s: &mut super::kin::Symbolic) -> Wrenches {
    (0..s.bodies.len())
        .map(|i| {
            let f = [0, 1, 2].map(|r| s.g.var(&format!("f{i}_{r}"), "f", None));
            let n = [0, 1, 2].map(|r| s.g.var(&format!("n{i}_{r}"), "n", None));
            (f, n)
        })
        .collect()
}

/// Values of the joint coordinates (rates, accelerations) and of the wrench symbols.
fn push_test_values(
    s: &super::kin::Symbolic,
    ext: &Wrenches,
    values: &mut Vec<(crate::sym::NodeId, f64)>,
) {
    for (k, c) in s.coords.iter().enumerate() {
        values.push((c.q, 0.4 - 0.37 * k as f64));
        values.push((c.qd, -0.6 + 0.29 * k as f64));
        values.push((c.qdd, 0.8 - 0.23 * k as f64));
    }
    for (i, (f, n)) in ext.iter().enumerate() {
        for r in 0..3 {
            values.push((f[r], 0.5 - 0.1 * (i + r) as f64));
            values.push((n[r], -0.2 + 0.07 * (i * r) as f64));
        }
    }
}

/// The link-frame `τ` (for each `(θ̇, θ̈, gravity, wrenches)` case) and `H` equal the world-frame
/// forms at `values`, to 1e-12; returns the link-frame `H` entries.
fn assert_link_frame_equals_world(
    s: &mut super::kin::Symbolic,
    values: &[(crate::sym::NodeId, f64)],
    ext: &Wrenches,
    cases: &[(bool, bool, bool, bool)],
) -> Vec<((usize, usize), crate::sym::NodeId)> {
    let close = |x: f64, y: f64, what: &str| {
        assert!(
            (x - y).abs() < 1e-12 * y.abs().max(1.0),
            "{what}: {x} vs {y}"
        );
    };
    for &(qd, qdd, grav, with_ext) in cases {
        let external = if with_ext { ext.clone() } else { Vec::new() };
        let a = s.rnea(qd, qdd, grav, &external);
        let b = s.rnea_world(qd, qdd, grav, &external);
        assert_eq!(a.len(), b.len());
        for (k, (x, y)) in a.iter().zip(&b).enumerate() {
            let what = format!("τ{k} (θ̇ {qd}, θ̈ {qdd}, g {grav}, wrenches {with_ext})");
            close(s.g.eval(*x, values), s.g.eval(*y, values), &what);
        }
    }
    let a = s.mass_matrix_upper();
    let b = s.mass_matrix_upper_world();
    assert_eq!(a.len(), b.len());
    for (((ka, la), ea), ((kb, lb), eb)) in a.iter().zip(&b) {
        assert_eq!((ka, la), (kb, lb));
        close(
            s.g.eval(*ea, values),
            s.g.eval(*eb, values),
            &format!("H{ka}{la}"),
        );
    }
    a
}
