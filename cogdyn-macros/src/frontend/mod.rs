//! What both languages share before the model: one error context ([`Ctxt`]), one options
//! attribute ([`options`]), one naming scheme ([`naming`]) and one way to suggest a name
//! ([`suggest`]).
//!
//! The planar front end (`ast` → `check`) and the spatial one (`spatial::parse` →
//! `spatial::build`, with URDF import) both report through these, so an error reads the same
//! whichever language the user writes.

pub mod ctxt;
pub mod naming;
pub mod options;
pub mod suggest;
pub mod values;

pub use ctxt::Ctxt;
