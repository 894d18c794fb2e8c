//! Independent numeric references for the cogdyn test suite.
//!
//! Nothing here uses cogdyn: the mechanisms are plain `f64` data ([`model`]) and every number is
//! computed by a method different from the generated COG-Jacobian code:
//!
//! - [`rnea`]: planar recursive Newton–Euler for open chains and branched trees;
//! - [`absolute`]: Lagrange multipliers in absolute (COG) coordinates, Haug's method, for trees,
//!   closed loops and redundant actuation;
//! - [`profile`]: the quintic rest-to-rest motion used by every example;
//! - [`mechanisms`]: the issues' example mechanisms as data, with assembly guesses;
//! - [`rng`]: a seeded xorshift generator (no extra crates).
//!
//! Each test binary uses a subset, hence the module-wide `dead_code` allowance.
#![allow(dead_code, unused_imports)]

pub mod absolute;
pub mod checks;
pub mod mechanisms;
pub mod model;
pub mod profile;
pub mod rnea;
pub mod rng;
