//! Syntax of the spatial `cog_mechanism!` language (items are checked in `build`).
//!
//! ```text
//! Definition := Attr* Vis `struct` Ident `;` Item*
//! Item       := Attr* ( `spatial` `;`
//!                     | `param` Ident `=` Expr `;`
//!                     | Key `:` Expr `;`                 gravity, urdf, root, tip, tips, actuated, frames
//!                     | `lock` `:` `{` (Name `:` Expr),* `}` `;`
//!                     | `link` Ident `{` Entries `}`
//!                     | `joint` Ident `:` Ident `{` Entries `}`
//!                     | `frame` Ident `{` Entries `}`
//!                     | `loop` Ident `:` Ident `{` Entries `}` )
//! Entries    := (Ident `:` Expr | Ident),* `,`?      a bare `Ident` is a flag (`active`)
//! Name       := Ident | "string"
//! ```

use syn::parse::{Parse, ParseStream};
use syn::{Attribute, Expr, Ident, LitStr, Token, Visibility, braced};

pub struct Input {
    pub attrs: Vec<Attribute>,
    pub vis: Visibility,
    pub name: Ident,
    pub items: Vec<Item>,
    /// Syntax errors of items that could not be parsed; parsing goes on with the next item
    /// (after the item's `;` or its `{ … }` block), so every broken item is reported at once.
    pub errors: Vec<syn::Error>,
}

/// `key: value` inside a block.
pub struct Entry {
    pub key: Ident,
    pub value: Expr,
}

/// A name written as an identifier or a string (URDF names may not be identifiers).
pub struct Name {
    pub text: String,
    pub span: proc_macro2::Span,
}

pub enum Item {
    Spatial {
        key: Ident,
    },
    Param {
        attrs: Vec<Attribute>,
        name: Ident,
        value: Expr,
    },
    Setting {
        key: Ident,
        value: Expr,
    },
    Lock {
        key: Ident,
        entries: Vec<(Name, Expr)>,
    },
    Link {
        name: Ident,
        body: Vec<Entry>,
    },
    Joint {
        name: Ident,
        kind: Ident,
        body: Vec<Entry>,
    },
    Frame {
        name: Ident,
        body: Vec<Entry>,
    },
    Loop {
        name: Ident,
        kind: Ident,
        body: Vec<Entry>,
    },
}

impl Parse for Name {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        if input.peek(LitStr) {
            let s: LitStr = input.parse()?;
            Ok(Name {
                text: s.value(),
                span: s.span(),
            })
        } else {
            let i: Ident = input.parse()?;
            Ok(Name {
                text: crate::frontend::naming::name(&i),
                span: i.span(),
            })
        }
    }
}

fn entries(input: ParseStream) -> syn::Result<Vec<Entry>> {
    let content;
    braced!(content in input);
    let mut out = Vec::new();
    while !content.is_empty() {
        let key: Ident = content.parse()?;
        let value: Expr = if content.is_empty() || content.peek(Token![,]) {
            // A flag: `active` reads as `active: true`.
            Expr::Lit(syn::ExprLit {
                attrs: Vec::new(),
                lit: syn::Lit::Bool(syn::LitBool::new(true, key.span())),
            })
        } else {
            content.parse::<Token![:]>()?;
            content.parse()?
        };
        out.push(Entry { key, value });
        if content.is_empty() {
            break;
        }
        content.parse::<Token![,]>()?;
    }
    Ok(out)
}

impl Parse for Input {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let attrs = input.call(Attribute::parse_outer)?;
        let vis: Visibility = input.parse()?;
        input.parse::<Token![struct]>()?;
        let name: Ident = input.parse()?;
        input.parse::<Token![;]>()?;
        let mut items = Vec::new();
        let mut errors = Vec::new();
        while !input.is_empty() {
            let tokens = next_item_tokens(input)?;
            match syn::parse::Parser::parse2(parse_item, tokens) {
                Ok(item) => items.push(item),
                Err(e) => errors.push(e),
            }
        }
        Ok(Input {
            attrs,
            vis,
            name,
            items,
            errors,
        })
    }
}

/// The tokens of the next item: up to its first top-level `;`, or its `{ … }` block (and a
/// `;` right after it, as in `lock: { … };`). Recovery after a syntax error resumes there.
fn next_item_tokens(input: ParseStream) -> syn::Result<proc_macro2::TokenStream> {
    use proc_macro2::{Delimiter, TokenTree};
    input.step(|cursor| {
        let mut rest = *cursor;
        let mut out = Vec::new();
        while let Some((tt, next)) = rest.token_tree() {
            rest = next;
            let end = match &tt {
                TokenTree::Punct(p) => p.as_char() == ';',
                TokenTree::Group(g) => g.delimiter() == Delimiter::Brace,
                _ => false,
            };
            let brace = matches!(&tt, TokenTree::Group(_));
            out.push(tt);
            if end {
                if brace
                    && let Some((semi, next)) = rest.token_tree()
                    && matches!(&semi, TokenTree::Punct(p) if p.as_char() == ';')
                {
                    out.push(semi);
                    rest = next;
                }
                break;
            }
        }
        Ok((out.into_iter().collect(), rest))
    })
}

/// One item (see the grammar in the module docs).
fn parse_item(input: ParseStream) -> syn::Result<Item> {
    let item_attrs = input.call(Attribute::parse_outer)?;
    let key: Ident = input.call(syn::ext::IdentExt::parse_any)?;
    let item = match key.to_string().as_str() {
        "spatial" => {
            input.parse::<Token![;]>()?;
            Item::Spatial { key }
        }
        "param" => {
            let name: Ident = input.parse()?;
            input.parse::<Token![=]>()?;
            let value: Expr = input.parse()?;
            input.parse::<Token![;]>()?;
            Item::Param {
                attrs: item_attrs,
                name,
                value,
            }
        }
        "link" => Item::Link {
            name: input.parse()?,
            body: entries(input)?,
        },
        "frame" => Item::Frame {
            name: input.parse()?,
            body: entries(input)?,
        },
        "joint" => {
            let name: Ident = input.parse()?;
            input.parse::<Token![:]>()?;
            let kind: Ident = input.parse()?;
            Item::Joint {
                name,
                kind,
                body: entries(input)?,
            }
        }
        "loop" => {
            let name: Ident = input.call(syn::ext::IdentExt::parse_any)?;
            input.parse::<Token![:]>()?;
            let kind: Ident = input.parse()?;
            Item::Loop {
                name,
                kind,
                body: entries(input)?,
            }
        }
        "lock" => {
            input.parse::<Token![:]>()?;
            let content;
            braced!(content in input);
            let mut list = Vec::new();
            while !content.is_empty() {
                let n: Name = content.parse()?;
                content.parse::<Token![:]>()?;
                let v: Expr = content.parse()?;
                list.push((n, v));
                if content.is_empty() {
                    break;
                }
                content.parse::<Token![,]>()?;
            }
            input.parse::<Token![;]>()?;
            Item::Lock { key, entries: list }
        }
        "gravity" | "urdf" | "root" | "base" | "tip" | "tips" | "actuated" | "independent"
        | "frames" => {
            input.parse::<Token![:]>()?;
            let value: Expr = input.parse()?;
            input.parse::<Token![;]>()?;
            Item::Setting { key, value }
        }
        other => {
            return Err(syn::Error::new(
                key.span(),
                format!(
                    "unknown item `{other}` in a spatial mechanism (expected `spatial`, `param`, `gravity`, `link`, `joint`, `frame`, `loop`, `urdf`, `root`, `base`, `tip`, `tips`, `actuated`, `independent`, `lock` or `frames`)"
                ),
            ));
        }
    };
    if !input.is_empty() {
        return Err(input.error("unexpected tokens after the item"));
    }
    Ok(item)
}
