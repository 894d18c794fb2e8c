//! Procedural macro of [cogdyn](https://docs.rs/cogdyn).
//!
//! The macro is a thin shim: every phase is an ordinary module tested on `proc_macro2` tokens.
//! Data flows one way ([`expand`]):
//!
//! 1. front end: the language is chosen ([`spatial::is_spatial`]); its syntax is parsed (`ast`,
//!    `spatial::parse`) and checked (`check`, `spatial::build`, URDF in `spatial::urdf`) with
//!    the shared [`frontend`] (one error context, options, value language, names);
//! 2. model: plain data, no `syn` types (`model`, `spatial::model`);
//! 3. symbols: `g_i(θ)`, `G_i`, `Ġ_i θ̇`, `H`, `τ`, … in the engine [`sym`] (`dynamics`,
//!    `spatial::kin`);
//! 4. emission: every kernel through [`emit`] (straight-line, CSE'd, documented) by the back
//!    ends' `codegen`.
//!
//! No user input makes the macro panic: every problem is a compile error on its token
//! (`fuzz_tests` checks thousands of mutated definitions).

use quote::ToTokens;

#[cfg(test)]
mod api_doc_tests;
mod ast;
mod check;
mod codegen;
mod derivatives;
mod dynamics;
mod emit;
mod frontend;
#[cfg(test)]
mod fuzz_tests;
mod model;
mod rank;
mod spatial;
mod sym;
mod value;

/// Generates closed-form COG-Jacobian dynamics for a planar or spatial link mechanism.
///
/// The input is spatial (3D, or a URDF import) when one of its items is `spatial;` or
/// `urdf: "…";`; otherwise it is the planar language. Both languages, their defaults and
/// the generated API: the module `cogdyn::language`.
#[proc_macro]
pub fn cog_mechanism(input: proc_macro::TokenStream) -> proc_macro::TokenStream {
    expand(input.into()).into()
}

/// The whole macro on `proc_macro2` tokens: front end, model, symbols, emission; after a
/// definition error, the errors and a fallback struct (so that uses of it add no cascade).
fn expand(input: proc_macro2::TokenStream) -> proc_macro2::TokenStream {
    if spatial::is_spatial(&input) {
        return spatial::expand(input);
    }
    let def = match syn::parse2::<ast::Definition>(input) {
        Ok(def) => def,
        Err(err) => return err.into_compile_error(),
    };
    match check::check(&def).and_then(|mech| codegen::generate(&mech)) {
        Ok(out) => out,
        // A placeholder struct keeps one error from cascading into "cannot find type".
        Err(err) => {
            let mut out = err.into_compile_error();
            out.extend(codegen::fallback(
                &def.vis.to_token_stream(),
                &frontend::naming::user_ident(&frontend::naming::name(&def.name)),
            ));
            out
        }
    }
}
