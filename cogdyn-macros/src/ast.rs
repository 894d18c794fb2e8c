//! Syntax of the `cog_mechanism!` language.
//!
//! ```text
//! Definition := Attr* Vis `struct` Ident `;` Item*
//! Item       := Attr* ( `param` Ident `=` Value `;`
//!                     | `gravity` `:` Value `;`
//!                     | `link` Ident Body
//!                     | `joint` Ident `:` Ident Body          a tree joint: one coordinate
//!                     | `loop` Ident `:` Ident Body )        a loop-closing joint: constraints
//! Body       := `{` ( Entry ( `,` Entry )* `,`? )? `}`
//! Entry      := Ident ( `:` Value | Body | <nothing> )      value, block, or flag
//! Value      := token trees up to the next top-level `,` (in a body) or `;` (after an item)
//! ```
//!
//! What the values mean is `check`'s business; for reference, the fields are
//!
//! ```text
//! link   { mass: S, inertia: S, cog: V, points { NAME: V, ... }? }
//! joint  { parent: LINK | ground, child: LINK, at: V?, angle: S?, axis: V?, active?, follows: S? }
//! loop   { parent: LINK | ground, child: LINK, at: V?, child_at: V?, angle: S?, axis: V? }
//! S      := number | PARAM | PI | JOINT | S (+ - * /) S | -S | (S) | FUNC(S, ...)
//! V      := [S, S]
//! FUNC   := sin | cos | sqrt | atan2                       (atan2(y, x))
//! ```
//!
//! A `JOINT` (the coordinate of a tree joint) is only allowed in `follows`. A joint kind is
//! `revolute` or `prismatic`; `axis` belongs to `prismatic` only.
//!
//! Only the item structure is parsed strictly. Bodies are generic entry lists whose values stay
//! tokens: `check` gives them meaning, so an unknown field or a bad value becomes one error among
//! many instead of the end of parsing. Syntax errors after the header are recovered from as well:
//! a malformed item is kept as [`Item::Error`] and parsing resumes at the next item; a malformed
//! entry is kept in [`Body::errors`] and parsing resumes after the next `,`. Only a malformed
//! header (`attrs vis struct Name;`) fails the parse, so `attrs`, `vis` and `name` are always
//! available to the fallback emitter.

use proc_macro2::{Delimiter, Spacing, TokenStream, TokenTree};
use syn::buffer::Cursor;
use syn::parse::{Parse, ParseStream};
use syn::{Attribute, Ident, Token, Visibility, braced, token};

/// The item keywords (and `loop`, a Rust keyword: `Token![loop]`). Field names are plain
/// identifiers, interpreted by `check`.
pub mod kw {
    syn::custom_keyword!(param);
    syn::custom_keyword!(gravity);
    syn::custom_keyword!(link);
    syn::custom_keyword!(joint);
}

/// A whole `cog_mechanism! { ... }` input.
#[derive(Debug)]
pub struct Definition {
    /// Outer attributes of the generated struct (doc comments).
    pub attrs: Vec<Attribute>,
    pub vis: Visibility,
    pub name: Ident,
    /// Items in source order, including the ones that failed to parse.
    pub items: Vec<Item>,
}

#[derive(Debug)]
pub enum Item {
    Param(Param),
    Gravity(Gravity),
    Link(Link),
    Joint(Joint),
    /// A loop-closing joint: the same syntax as a tree joint after its keyword.
    Loop(Joint),
    /// A syntax error; the tokens up to the next item were skipped.
    Error(ItemError),
}

/// A malformed item, with as much of its head as could be read, so that `check` does not
/// report what the item would have declared as unknown.
#[derive(Debug)]
pub struct ItemError {
    pub error: syn::Error,
    /// The first identifier of the item (`link`, or an unknown keyword).
    pub keyword: Option<Ident>,
    /// The identifier after it, e.g. the link's name.
    pub name: Option<Ident>,
}

/// `param NAME = VALUE;`: a runtime parameter with its default.
#[derive(Debug)]
pub struct Param {
    pub attrs: Vec<Attribute>,
    pub name: Ident,
    pub eq_token: Token![=],
    pub value: Value,
}

/// `gravity: VALUE;`
#[derive(Debug)]
pub struct Gravity {
    pub attrs: Vec<Attribute>,
    pub gravity_token: kw::gravity,
    pub colon_token: Token![:],
    pub value: Value,
}

/// `link NAME { ... }`
#[derive(Debug)]
pub struct Link {
    pub attrs: Vec<Attribute>,
    pub name: Ident,
    pub body: Body,
}

/// `joint NAME: KIND { ... }`, or `loop NAME: KIND { ... }` ([`Item::Loop`]).
#[derive(Debug)]
pub struct Joint {
    pub attrs: Vec<Attribute>,
    pub name: Ident,
    pub kind: Ident,
    pub body: Body,
}

/// `{ entry, entry, ... }`, with the syntax errors of the entries that were skipped.
#[derive(Debug)]
pub struct Body {
    pub entries: Vec<Entry>,
    /// Syntax errors inside these braces (not inside nested blocks, which keep their own).
    pub errors: Vec<syn::Error>,
}

/// `key: value`, `key { ... }` or a bare `key`.
#[derive(Debug)]
pub struct Entry {
    pub key: Ident,
    pub value: EntryValue,
}

#[derive(Debug)]
pub enum EntryValue {
    /// A bare key, e.g. `active`.
    Flag,
    /// `key: value`.
    Value {
        colon_token: Token![:],
        value: Value,
    },
    /// `key { ... }`, e.g. `points { tip: [0.1, 0.0] }`.
    Block(Body),
}

/// Uninterpreted value tokens; possibly empty (`check` reports that at the preceding `:`/`=`).
#[derive(Debug)]
pub struct Value {
    pub tokens: TokenStream,
}

impl Parse for Definition {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let attrs = input.call(Attribute::parse_outer)?;
        let vis: Visibility = input.parse()?;
        if !input.peek(Token![struct]) {
            return Err(input.error("expected `struct Name;`: a mechanism starts with its struct"));
        }
        input.parse::<Token![struct]>()?;
        let name = input.parse()?;
        if !input.peek(Token![;]) {
            // `struct Name { .. }` is the likely mistake: the fields are generated.
            return Err(input.error(
                "expected `;` after the struct name: the fields of a mechanism are generated",
            ));
        }
        input.parse::<Token![;]>()?;
        let mut items = Vec::new();
        while !input.is_empty() {
            let start = input.cursor();
            match input.parse() {
                Ok(item) => items.push(item),
                Err(error) => {
                    let (keyword, name) = item_head(start);
                    items.push(Item::Error(ItemError {
                        error,
                        keyword,
                        name,
                    }));
                    skip_to_next_item(input, start);
                }
            }
        }
        Ok(Definition {
            attrs,
            vis,
            name,
            items,
        })
    }
}

impl Parse for Item {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let attrs = input.call(Attribute::parse_outer)?;
        let lookahead = input.lookahead1();
        if lookahead.peek(kw::param) {
            input.parse::<kw::param>()?;
            let name = input.parse()?;
            let eq_token = input.parse()?;
            let value = Value::parse_until(input, ends_item_value);
            input.parse::<Token![;]>()?;
            Ok(Item::Param(Param {
                attrs,
                name,
                eq_token,
                value,
            }))
        } else if lookahead.peek(kw::gravity) {
            let gravity_token = input.parse()?;
            let colon_token = input.parse()?;
            let value = Value::parse_until(input, ends_item_value);
            input.parse::<Token![;]>()?;
            Ok(Item::Gravity(Gravity {
                attrs,
                gravity_token,
                colon_token,
                value,
            }))
        } else if lookahead.peek(kw::link) {
            input.parse::<kw::link>()?;
            Ok(Item::Link(Link {
                attrs,
                name: input.parse()?,
                body: input.parse()?,
            }))
        } else if lookahead.peek(kw::joint) {
            input.parse::<kw::joint>()?;
            let name = input.parse()?;
            input.parse::<Token![:]>()?;
            Ok(Item::Joint(Joint {
                attrs,
                name,
                kind: input.parse()?,
                body: input.parse()?,
            }))
        } else if lookahead.peek(Token![loop]) {
            input.parse::<Token![loop]>()?;
            let name = input.parse()?;
            input.parse::<Token![:]>()?;
            Ok(Item::Loop(Joint {
                attrs,
                name,
                kind: input.parse()?,
                body: input.parse()?,
            }))
        } else if input.peek(Ident) {
            let ident: Ident = input.parse()?;
            Err(syn::Error::new(
                ident.span(),
                format!(
                    "unknown item `{ident}`; expected one of: {}",
                    ITEM_KEYWORDS.join(", ")
                ),
            ))
        } else {
            Err(lookahead.error())
        }
    }
}

impl Parse for Body {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let content;
        braced!(content in input);
        let mut entries = Vec::new();
        let mut errors = Vec::new();
        while !content.is_empty() {
            match content.parse::<Entry>() {
                Ok(entry) => entries.push(entry),
                Err(err) => {
                    errors.push(err);
                    skip_past_comma(&content);
                    continue;
                }
            }
            if content.is_empty() || content.parse::<Option<Token![,]>>()?.is_some() {
                continue;
            }
            if starts_entry(content.cursor()) {
                // `mass: 1 inertia: 2`: the value stopped before `inertia`, keep going from there.
                errors.push(content.error("expected `,` between fields"));
            } else {
                errors.push(content.error("expected `,`"));
                skip_past_comma(&content);
            }
        }
        Ok(Body { entries, errors })
    }
}

impl Parse for Entry {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        if !input.peek(Ident) {
            return Err(input.error("expected a field name"));
        }
        let key: Ident = input.parse()?;
        let value = if input.peek(Token![:]) && !input.peek(Token![::]) {
            EntryValue::Value {
                colon_token: input.parse()?,
                value: Value::parse_until(input, ends_entry_value),
            }
        } else if input.peek(token::Brace) {
            EntryValue::Block(input.parse()?)
        } else if input.is_empty() || input.peek(Token![,]) {
            EntryValue::Flag
        } else {
            return Err(input.error(format!("expected `:` after field name `{key}`")));
        };
        Ok(Entry { key, value })
    }
}

impl Value {
    /// Takes token trees up to (not including) the first one where `stop` holds, or the end.
    fn parse_until(input: ParseStream, stop: fn(Cursor) -> bool) -> Value {
        let step = input.step(|cursor| {
            let mut rest = *cursor;
            let mut tokens = TokenStream::new();
            while let Some((tt, next)) = rest.token_tree() {
                if stop(rest) {
                    break;
                }
                tokens.extend([tt]);
                rest = next;
            }
            Ok((Value { tokens }, rest))
        });
        // The closure never fails.
        step.unwrap_or_else(|_| Value {
            tokens: TokenStream::new(),
        })
    }

    pub fn is_empty(&self) -> bool {
        self.tokens.is_empty()
    }
}

fn is_punct(cursor: Cursor, ch: char) -> bool {
    cursor.punct().is_some_and(|(p, _)| p.as_char() == ch)
}

/// `key:` (not `key::`), the start of an entry with a value.
fn starts_entry(cursor: Cursor) -> bool {
    cursor.ident().is_some_and(|(_, rest)| {
        rest.punct()
            .is_some_and(|(p, _)| p.as_char() == ':' && p.spacing() == Spacing::Alone)
    })
}

/// An entry's value ends at the next `,`, or at the next `key:` if the `,` is missing (a value
/// never contains `name:`).
fn ends_entry_value(cursor: Cursor) -> bool {
    is_punct(cursor, ',') || starts_entry(cursor)
}

/// The keywords that start an item.
const ITEM_KEYWORDS: &[&str] = &["param", "gravity", "link", "joint", "loop"];

/// Where a top-level item may start: an item keyword or an attribute (e.g. a doc comment).
fn starts_item(cursor: Cursor) -> bool {
    if let Some((ident, _)) = cursor.ident() {
        ITEM_KEYWORDS.iter().any(|kw| ident == kw)
    } else {
        is_punct(cursor, '#')
    }
}

/// A `param` or `gravity` value ends at its `;`, or at the next item if the `;` is missing.
fn ends_item_value(cursor: Cursor) -> bool {
    is_punct(cursor, ';') || starts_item(cursor)
}

/// The first two identifiers of an item, after its attributes.
fn item_head(mut cursor: Cursor) -> (Option<Ident>, Option<Ident>) {
    while is_punct(cursor, '#') {
        let Some((_, after_pound)) = cursor.punct() else {
            break;
        };
        let Some((_, _, after_attr)) = after_pound.group(Delimiter::Bracket) else {
            break;
        };
        cursor = after_attr;
    }
    match cursor.ident() {
        Some((keyword, rest)) => (Some(keyword), rest.ident().map(|(name, _)| name)),
        None => (None, None),
    }
}

/// Error recovery at the top level: skips past the next `;` or `{ ... }`, or up to the next
/// item keyword, always making progress from `start` (where the failed item began).
fn skip_to_next_item(input: ParseStream, start: Cursor) {
    let _ = input.step(|cursor| {
        let mut rest = *cursor;
        while let Some((tt, next)) = rest.token_tree() {
            if rest != start && starts_item(rest) {
                break;
            }
            rest = next;
            match tt {
                TokenTree::Punct(p) if p.as_char() == ';' => break,
                TokenTree::Group(g) if g.delimiter() == Delimiter::Brace => break,
                _ => {}
            }
        }
        Ok(((), rest))
    });
}

/// Error recovery inside a body: skips past the next `,` (or to the closing brace).
fn skip_past_comma(input: ParseStream) {
    let _ = input.step(|cursor| {
        let mut rest = *cursor;
        while let Some((tt, next)) = rest.token_tree() {
            rest = next;
            if matches!(tt, TokenTree::Punct(p) if p.as_char() == ',') {
                break;
            }
        }
        Ok(((), rest))
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use quote::quote;

    fn parse(tokens: TokenStream) -> Definition {
        syn::parse2(tokens).expect("header parses")
    }

    fn link(item: &Item) -> &Link {
        match item {
            Item::Link(link) => link,
            other => panic!("not a link: {other:?}"),
        }
    }

    fn value(entry: &Entry) -> &Value {
        match &entry.value {
            EntryValue::Value { value, .. } => value,
            other => panic!("not a value: {other:?}"),
        }
    }

    fn errors(def: &Definition) -> Vec<String> {
        let mut out = Vec::new();
        for item in &def.items {
            match item {
                Item::Error(err) => out.push(err.error.to_string()),
                Item::Link(Link { body, .. })
                | Item::Joint(Joint { body, .. })
                | Item::Loop(Joint { body, .. }) => {
                    out.extend(body.errors.iter().map(ToString::to_string));
                }
                _ => {}
            }
        }
        out
    }

    #[test]
    fn parses_every_item_kind() {
        let def = parse(quote! {
            /// Doc.
            pub struct Arm;
            /// Gravity.
            param g = 9.81;
            gravity: [0.0, -g];
            link a { mass: 1, inertia: 0.1, cog: [0.5, 0.0], points { tip: [1.0, 0.0] }, }
            joint j: revolute { parent: ground, child: a, active }
        });
        assert_eq!(def.name, "Arm");
        assert_eq!(def.attrs.len(), 1);
        assert!(matches!(def.vis, Visibility::Public(_)));
        assert_eq!(def.items.len(), 4);
        assert!(errors(&def).is_empty());

        match &def.items[..] {
            [
                Item::Param(p),
                Item::Gravity(g),
                Item::Link(l),
                Item::Joint(j),
            ] => {
                assert_eq!(p.name, "g");
                assert_eq!(p.attrs.len(), 1);
                assert_eq!(p.value.tokens.to_string(), "9.81");

                assert_eq!(g.value.tokens.to_string(), quote!([0.0, -g]).to_string());

                let keys: Vec<String> = l.body.entries.iter().map(|e| e.key.to_string()).collect();
                assert_eq!(keys, ["mass", "inertia", "cog", "points"]);
                let cog = value(&l.body.entries[2]);
                assert_eq!(cog.tokens.to_string(), quote!([0.5, 0.0]).to_string());
                match &l.body.entries[3].value {
                    EntryValue::Block(points) => assert_eq!(points.entries[0].key, "tip"),
                    other => panic!("not a block: {other:?}"),
                }

                assert_eq!(j.kind, "revolute");
                assert!(matches!(j.body.entries[2].value, EntryValue::Flag));
            }
            other => panic!("unexpected items: {other:?}"),
        }
    }

    #[test]
    fn values_extend_to_the_next_top_level_comma() {
        let def = parse(quote! {
            struct S;
            link a { mass: 2.0 * (m + 1), cog: [f(1, 2), 0] }
        });
        let values: Vec<String> = link(&def.items[0])
            .body
            .entries
            .iter()
            .map(|e| value(e).tokens.to_string())
            .collect();
        assert_eq!(
            values,
            [
                quote!(2.0 * (m + 1)).to_string(),
                quote!([f(1, 2), 0]).to_string()
            ]
        );
    }

    #[test]
    fn header_is_required() {
        let err = syn::parse2::<Definition>(quote!(link a {})).unwrap_err();
        assert!(
            err.to_string().starts_with("expected `struct Name;`"),
            "{err}"
        );
        let err = syn::parse2::<Definition>(quote!(
            struct S {}
        ))
        .unwrap_err();
        assert!(
            err.to_string()
                .starts_with("expected `;` after the struct name"),
            "{err}"
        );
    }

    #[test]
    fn recovers_from_item_syntax_errors() {
        let def = parse(quote! {
            pub(crate) struct S;
            lnk a { mass: 1 }
            param m = 1.0
            link b { mass 1.0, inertia: 2.0, 7: 3, cog: [0, 0] }
            joint j revolute { parent: ground }
            link c { mass: 1 }
        });
        assert_eq!(def.name, "S");
        assert_eq!(
            errors(&def),
            [
                "unknown item `lnk`; expected one of: param, gravity, link, joint, loop",
                "expected `;`",
                "expected `:` after field name `mass`",
                "expected a field name",
                "expected `:`",
            ]
        );
        // The items around the errors are still there.
        let names: Vec<String> = def
            .items
            .iter()
            .filter_map(|item| match item {
                Item::Link(l) => Some(l.name.to_string()),
                _ => None,
            })
            .collect();
        assert_eq!(names, ["b", "c"]);
        let heads: Vec<(String, String)> = def
            .items
            .iter()
            .filter_map(|item| match item {
                Item::Error(ItemError {
                    keyword: Some(k),
                    name: Some(n),
                    ..
                }) => Some((k.to_string(), n.to_string())),
                _ => None,
            })
            .collect();
        let heads: Vec<(&str, &str)> = heads.iter().map(|(k, n)| (&k[..], &n[..])).collect();
        assert_eq!(heads, [("lnk", "a"), ("param", "m"), ("joint", "j")]);
        let b = link(&def.items[2]);
        let keys: Vec<String> = b.body.entries.iter().map(|e| e.key.to_string()).collect();
        assert_eq!(keys, ["inertia", "cog"]);
    }

    #[test]
    fn parses_loop_joints() {
        let def = parse(quote! {
            struct FourBar;
            /// The cut.
            loop C: revolute { parent: coupler, child: rocker, child_at: [0.2, 0.0] }
            loop S prismatic { parent: ground }
            joint B: revolute { parent: crank, child: coupler, follows: -D }
        });
        assert_eq!(errors(&def), ["expected `:`"]);
        match &def.items[..] {
            [Item::Loop(c), Item::Error(s), Item::Joint(b)] => {
                assert_eq!(
                    (c.name.to_string(), c.kind.to_string()),
                    ("C".into(), "revolute".into())
                );
                assert_eq!(c.attrs.len(), 1);
                let keys: Vec<String> = c.body.entries.iter().map(|e| e.key.to_string()).collect();
                assert_eq!(keys, ["parent", "child", "child_at"]);
                let head = (
                    s.keyword.as_ref().map(Ident::to_string),
                    s.name.as_ref().map(Ident::to_string),
                );
                assert_eq!(head, (Some("loop".into()), Some("S".into())));
                assert_eq!(
                    value(&b.body.entries[2]).tokens.to_string(),
                    quote!(-D).to_string()
                );
            }
            other => panic!("unexpected items: {other:?}"),
        }
    }

    #[test]
    fn missing_semicolon_does_not_swallow_the_next_item() {
        let def = parse(quote! {
            struct S;
            param m = 1.0
            /// Doc.
            link a { mass: m }
        });
        assert_eq!(errors(&def), ["expected `;`"]);
        assert!(matches!(def.items.last(), Some(Item::Link(_))));
    }

    #[test]
    fn empty_values_are_kept_for_check() {
        let def = parse(quote! { struct S; link a { mass: , cog: [0, 0] } });
        let l = link(&def.items[0]);
        assert!(value(&l.body.entries[0]).is_empty());
        assert_eq!(l.body.entries.len(), 2);
    }
}
