//! The API tables of the README and of the language reference (`docs/language.md`, rendered as
//! `cogdyn::language`) against the code the macro generates: every method a table names is
//! generated under that name, every public method generated for a tree with the default options
//! (a planar and a spatial one) is in the reference's table, and the README's table is the
//! reference's planar column. (Methods of closed loops, floating bases and options are listed in
//! the reference's text, not its table.)

use std::collections::BTreeSet;

use proc_macro2::{TokenStream, TokenTree};
use quote::quote;

const README: &str = include_str!("../../README.md");
const LANGUAGE: &str = include_str!("../../docs/language.md");

/// The rows of the Markdown table whose header row starts with `header`, split into cells.
fn table(text: &str, header: &str) -> Vec<Vec<String>> {
    let mut lines = text.lines().skip_while(|l| !l.starts_with(header));
    assert!(lines.next().is_some(), "no table headed {header:?}");
    lines
        .skip(1) // the `|---|` row
        .take_while(|l| l.starts_with('|'))
        .map(|l| {
            let inner = l.trim().trim_start_matches('|').trim_end_matches('|');
            inner.split(" | ").map(|c| c.trim().to_string()).collect()
        })
        .collect()
}

/// Method names in a cell: each backticked `name(…)`, with the placeholders `<link>`, `<p>`
/// and `<f>` replaced by the test mechanisms' link, point and frame.
fn methods(cell: &str) -> Vec<String> {
    cell.split('`')
        .skip(1)
        .step_by(2)
        .filter_map(|code| {
            let name = code.split('(').next()?;
            let name = name
                .replace("<link>", "upper")
                .replace("<p>", "tip")
                .replace("<f>", "tcp");
            (code.contains('(') && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
                .then_some(name)
        })
        .collect()
}

/// Every `pub fn NAME` in an expansion.
fn public_fns(ts: TokenStream, out: &mut BTreeSet<String>) {
    let toks: Vec<TokenTree> = ts.into_iter().collect();
    for (k, t) in toks.iter().enumerate() {
        match t {
            TokenTree::Group(g) => public_fns(g.stream(), out),
            TokenTree::Ident(i) if i == "fn" => {
                let public = k > 0 && matches!(&toks[k - 1], TokenTree::Ident(p) if p == "pub");
                if let (true, Some(TokenTree::Ident(name))) = (public, toks.get(k + 1)) {
                    out.insert(name.to_string());
                }
            }
            _ => {}
        }
    }
}

fn generated(def: TokenStream) -> BTreeSet<String> {
    let out = crate::expand(def);
    assert!(
        !out.to_string().contains("compile_error"),
        "the test mechanism expands without errors"
    );
    let mut fns = BTreeSet::new();
    public_fns(out, &mut fns);
    fns
}

#[test]
fn the_api_tables_name_what_is_generated() {
    let planar = generated(quote! {
        pub struct Arm;
        link upper { mass: 1.0, inertia: 0.1, cog: [0.1, 0.0], points { tip: [0.3, 0.0] } }
        link lower { mass: 1.0, inertia: 0.1, cog: [0.1, 0.0] }
        joint shoulder: revolute { parent: ground, child: upper, at: [0.0, 0.0] }
        joint elbow: revolute { parent: upper, child: lower, at: [0.3, 0.0] }
    });
    let spatial = generated(quote! {
        pub struct Arm;
        spatial;
        link upper { mass: 1.0, inertia: [0.1, 0.1, 0.1], cog: [0.1, 0.0, 0.0] }
        link lower { mass: 1.0, inertia: [0.1, 0.1, 0.1], cog: [0.1, 0.0, 0.0] }
        joint shoulder: revolute { parent: ground, child: upper, axis: [0.0, 0.0, 1.0] }
        joint elbow: revolute { parent: upper, child: lower, xyz: [0.3, 0.0, 0.0], axis: [0.0, 1.0, 0.0] }
        frame tcp { link: lower, xyz: [0.3, 0.0, 0.0] }
    });
    let reference = table(LANGUAGE, "| planar | spatial | result |");
    let (mut ref_planar, mut ref_spatial) = (BTreeSet::new(), BTreeSet::new());
    for row in &reference {
        let p = methods(&row[0]);
        let s = if row[1] == "same" {
            p.clone()
        } else {
            methods(&row[1])
        };
        ref_planar.extend(p);
        ref_spatial.extend(s);
    }
    let readme: BTreeSet<String> = table(README, "| method | result |")
        .iter()
        .flat_map(|row| methods(&row[0]))
        .collect();
    assert!(readme.len() >= 20 && ref_planar.len() >= 20 && ref_spatial.len() >= 20);
    assert_eq!(
        readme, ref_planar,
        "the README's API table is the language reference's planar column"
    );
    // `new` is the constructor, `Mechanism`'s methods are the trait's.
    let constructor = BTreeSet::from(["new".to_string()]);
    for (what, table, code) in [
        ("planar", &ref_planar, &planar),
        ("spatial", &ref_spatial, &spatial),
    ] {
        let missing: Vec<&String> = table.difference(code).collect();
        assert!(
            missing.is_empty(),
            "{what}: the reference names methods that are not generated: {missing:?}"
        );
        let undocumented: Vec<&String> = code
            .difference(table)
            .filter(|f| !constructor.contains(*f))
            // The placeholders stand for the first link; the second one's methods are the same.
            .filter(|f| !f.contains("_lower"))
            .collect();
        assert!(
            undocumented.is_empty(),
            "{what}: generated methods missing from the reference's table: {undocumented:?}"
        );
    }
}
