//! The `#[cogdyn(…)]` options attribute on the struct header, the same for both languages.

use super::Ctxt;

/// The attribute's name.
pub const COGDYN_ATTR: &str = "cogdyn";

/// Statements per generated function when the definition does not say (the brief's ~1,000
/// limit with margin: rustc's stack and compile time grow badly beyond it).
pub const DEFAULT_MAX_STATEMENTS: usize = 800;

/// The message for a bad `inertial_parameters = …` value.
const INERTIAL_PARAMETERS_VALUES: &str = "`inertial_parameters` must be `runtime` (a field the caller may change) or `constant` (folded into the kernels, the default)";

/// Options read from `#[cogdyn(…)]`.
#[derive(Clone, Copy, Debug)]
pub struct Options {
    /// `max_statements = N`: longest generated function before it is split into helpers.
    pub max_statements: usize,
    /// `derivatives = false`: no derivative, Coriolis or regressor methods (their expansion
    /// grows as the square of the joints: a 32-joint chain's take minutes to compile).
    pub derivatives: bool,
    /// `inertial_parameters = runtime`: every link's inertial parameters are a runtime field
    /// (`inertial_parameters: [T; P]`) instead of constants folded into the kernels. The span is
    /// the option's value, for errors where the language does not offer it.
    pub runtime_inertia: Option<proc_macro2::Span>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            max_statements: DEFAULT_MAX_STATEMENTS,
            derivatives: true,
            runtime_inertia: None,
        }
    }
}

/// Reads the header attributes: `#[cogdyn(…)]` options, doc comments (kept by the caller) and
/// anything else allowed on a struct; `#[derive]` is refused (the derives are generated).
/// Each option may be given once.
pub fn header_options(cx: &Ctxt, attrs: &[syn::Attribute]) -> Options {
    let mut options = Options::default();
    let mut seen_max = false;
    let mut seen_derivatives = false;
    let mut seen_inertia = false;
    for attr in attrs {
        if attr.path().is_ident("derive") {
            cx.error_spanned_by(
                attr,
                "the derives of a mechanism struct are generated; remove this attribute",
            );
        } else if attr.path().is_ident(COGDYN_ATTR) {
            let parsed = attr.parse_nested_meta(|meta| {
                if meta.path.is_ident("max_statements") {
                    if seen_max {
                        return Err(meta.error("duplicate cogdyn option `max_statements`"));
                    }
                    seen_max = true;
                    let lit: syn::LitInt = meta.value()?.parse()?;
                    match lit.base10_parse::<usize>() {
                        Ok(n) if n >= 1 => options.max_statements = n,
                        _ => {
                            return Err(syn::Error::new_spanned(
                                &lit,
                                "`max_statements` must be a positive integer",
                            ));
                        }
                    }
                    Ok(())
                } else if meta.path.is_ident("derivatives") {
                    if seen_derivatives {
                        return Err(meta.error("duplicate cogdyn option `derivatives`"));
                    }
                    seen_derivatives = true;
                    let value = meta.value()?;
                    let lit: syn::Lit = value.parse()?;
                    match &lit {
                        syn::Lit::Bool(b) => options.derivatives = b.value,
                        _ => {
                            return Err(syn::Error::new_spanned(
                                &lit,
                                "`derivatives` must be `true` or `false`",
                            ));
                        }
                    }
                    Ok(())
                } else if meta.path.is_ident("inertial_parameters") {
                    if seen_inertia {
                        return Err(meta.error("duplicate cogdyn option `inertial_parameters`"));
                    }
                    seen_inertia = true;
                    let value: syn::Ident = meta.value()?.parse().map_err(|e| {
                        syn::Error::new(e.span(), INERTIAL_PARAMETERS_VALUES)
                    })?;
                    if value == "runtime" {
                        options.runtime_inertia = Some(value.span());
                    } else if value != "constant" {
                        return Err(syn::Error::new_spanned(&value, INERTIAL_PARAMETERS_VALUES));
                    }
                    Ok(())
                } else {
                    Err(meta.error(
                        "unknown cogdyn option; expected `max_statements = N`, `derivatives = false` or `inertial_parameters = runtime`",
                    ))
                }
            });
            if let Err(e) = parsed {
                cx.syn_error(e);
            }
        }
    }
    options
}

/// The header attributes forwarded to the generated struct: all but `#[cogdyn(…)]`.
pub fn forwarded(attrs: &[syn::Attribute]) -> proc_macro2::TokenStream {
    let kept = attrs.iter().filter(|a| !a.path().is_ident(COGDYN_ATTR));
    quote::quote!(#(#kept)*)
}
