//! Bad-input test (issue 9, item 9): thousands of mutated mechanism definitions, fixed seed.
//!
//! Every case is fed to [`crate::expand`] under `catch_unwind`; the test asserts that nothing
//! panics and that every output is either accepted code (no `compile_error!`; the first
//! [`MAX_PARSED_ACCEPTED`] also parse as a Rust file) or well-formed `compile_error! { "…" }`
//! reports (the whole output parses as a Rust file), and that cases known to be bad (hand-written
//! ones marked [`Expect::Error`], single mutations that put a non-finite value in) are errors. The
//! mutations work on the token trees of a few valid seed definitions (planar, spatial, URDF
//! import); the URDF seed is also mutated as text and written to a temporary directory, to which
//! the definition refers by absolute path (`Path::join` with an absolute path replaces
//! `CARGO_MANIFEST_DIR`).
//!
//! Spans: outside a real macro invocation proc-macro2 uses its fallback spans, which carry no
//! location unless proc-macro2's `span-locations` feature is enabled. The test detects that at
//! run time (the `Debug` form of a fallback span is then `bytes(lo..hi)`; replacement tokens
//! get the span of the token they replace); with the feature it also checks that every error
//! points at a token of the input, except syn's errors at the end of the input, which syn puts
//! at the call site (in rustc: the macro invocation). Without the feature only the shape of the
//! errors is checked (`cargo test -p cogdyn-macros --features proc-macro2/span-locations
//! fuzz_tests` enables it for one run).
//!
//! `cargo test -p cogdyn-macros fuzz_tests -- --nocapture` prints a summary. Environment
//! overrides: `COGDYN_FUZZ_CASES` (number of mutated cases), `COGDYN_FUZZ_SEED`,
//! `COGDYN_FUZZ_DEPTH` (nesting of the deep hand-written cases), `COGDYN_FUZZ_VERBOSE` (print
//! the outcome of every hand-written case).
//!
//! A panic report gives the panic site, the frame where this crate entered the failing helper
//! (distinct entries are distinct panics) and a reproducer shrunk by deleting items, entries,
//! tokens and URDF elements or lines while the same panic persists. The cases run on an 8 MiB
//! thread, as rustc runs proc macros; a stack overflow aborts the test binary.

use std::cell::RefCell;
use std::fmt::Write as _;
use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use proc_macro2::{Delimiter, Group, Span, TokenStream, TokenTree};

/// Mutated cases per run (plus the seeds and the hand-written cases).
const DEFAULT_CASES: usize = 2000;
const DEFAULT_SEED: u64 = 0x0C06_D1A9_0009_0009;
/// Accepted outputs checked with `syn::parse2::<syn::File>` (the check is slow on big outputs).
const MAX_PARSED_ACCEPTED: usize = 60;
/// Stack of the fuzzing thread: rustc runs proc macros on an 8 MiB thread.
const STACK: usize = 8 << 20;
/// Expansions allowed per distinct panic while shrinking its reproducer.
const SHRINK_BUDGET: usize = 600;

// ---------------------------------------------------------------------------------------------
// Seeds

const TWO_LINK: &str = r#"
    /// The paper's Fig. 4(a) arm.
    pub struct TwoLink;
    param g = 0.0;
    gravity: [0.0, -g];
    link link1 { mass: 1.54e-2, inertia: 1.29e-5, cog: [0.05, 0.0], points { elbow: [0.10, 0.0] } }
    link link2 { mass: 1.54e-2, inertia: 1.29e-5, cog: [0.05, 0.0], points { tip: [0.10, 0.0] } }
    joint th1: revolute { parent: ground, child: link1, at: [0.0, 0.0], active }
    joint th2: revolute { parent: link1, child: link2, at: [0.10, 0.0], active }
"#;

const FOUR_BAR: &str = r#"
    pub struct FourBar;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank   { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link rocker  { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0] }
    joint B: revolute { parent: crank, child: coupler, at: [0.20, 0.0] }
    joint D: revolute { parent: ground, child: rocker, at: [0.20, 0.0], active }
    loop C: revolute { parent: coupler, child: rocker, at: [0.20, 0.0], child_at: [0.20, 0.0] }
"#;

const PARALLELOGRAM: &str = r#"
    pub struct Parallelogram;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank   { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link rocker  { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0], follows: D }
    joint B: revolute { parent: crank, child: coupler, at: [0.20, 0.0], follows: -D }
    joint D: revolute { parent: ground, child: rocker, at: [0.20, 0.0], active }
    loop C: revolute { parent: coupler, child: rocker, at: [0.20, 0.0], child_at: [0.20, 0.0] }
"#;

const SLIDER_CRANK: &str = r#"
    pub struct SliderCrank;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank  { mass: 0.5, inertia: 1e-4, cog: [0.025, 0.0] }
    link rod    { mass: 1.0, inertia: 4e-3, cog: [0.10, 0.0] }
    link slider { mass: 2.0, inertia: 1e-3, cog: [0.0, 0.0] }
    joint crank: revolute { parent: ground, child: crank, at: [0.0, 0.0], active }
    joint A: revolute { parent: crank, child: rod, at: [0.05, 0.0] }
    joint slide: prismatic { parent: ground, child: slider, at: [0.0, 0.0], axis: [1.0, 0.0] }
    loop B: revolute { parent: rod, child: slider, at: [0.20, 0.0] }
"#;

const CART_POLE: &str = r#"
    pub struct CartPole;
    param m = 2.0;
    gravity: [0.0, -9.81];
    link cart { mass: m, inertia: 0.1, cog: [0.0, 0.0] }
    link pole { mass: 0.5, inertia: 0.01, cog: [0.0, 0.5], points { tip: [0.0, 1.0] } }
    joint x: prismatic { parent: ground, child: cart, at: [0.0, 0.0], angle: PI / 6.0, axis: [1.0, 0.0], active }
    joint th: revolute { parent: cart, child: pole, at: [0.0, 0.1], angle: -PI / 2.0, active }
"#;

const SPATIAL_ARM: &str = r#"
    /// Three moving links and a welded tool.
    pub struct Arm3;
    spatial;
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
    link l1 { mass: 1.0, inertia: [0.01, 0.02, 0.03], cog: [0.0, 0.0, 0.1] }
    link l2 { mass: 0.5, inertia: [0.01, 0.0, 0.0, 0.01, 0.0, 0.02], cog: [0.1, 0.0, 0.0] }
    link l3 { mass: 0.2, inertia: [0.001, 0.001, 0.001], cog: [0.0, 0.0, 0.05] }
    link tool { mass: 0.1, inertia: [1e-4, 1e-4, 1e-4] }
    joint j1: revolute { parent: ground, child: l1, axis: [0.0, 0.0, 1.0] }
    joint j2: revolute { parent: l1, child: l2, xyz: [0.0, 0.0, 0.2], rpy: [PI / 2.0, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
    joint j3: prismatic { parent: l2, child: l3, xyz: [0.2, 0.0, 0.0], axis: [1.0, 0.0, 0.0] }
    joint weld: fixed { parent: l3, child: tool, xyz: [0.0, 0.0, 0.1] }
    frame tip { link: tool, xyz: [0.0, 0.0, 0.05], rpy: [0.0, 0.0, PI] }
"#;

const SPATIAL_FLOATING: &str = r#"
    /// A floating base with a branch and a prismatic joint.
    pub struct Flyer;
    spatial;
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
    link torso { mass: 3.0, inertia: [0.05, 0.06, 0.04], cog: [0.0, 0.0, 0.05] }
    link arm { mass: 0.8, inertia: [0.004, 0.005, 0.002], cog: [0.0, 0.1, 0.0] }
    link leg { mass: 1.1, inertia: [0.006, 0.007, 0.003], cog: [0.0, 0.0, -0.15] }
    link foot { mass: 0.2, inertia: [1e-4, 1e-4, 1e-4] }
    joint root: free { child: torso }
    joint shoulder: revolute { parent: torso, child: arm, xyz: [0.1, 0.2, 0.3], axis: [1.0, 0.0, 0.0] }
    joint hip: prismatic { parent: torso, child: leg, xyz: [0.0, -0.1, -0.2], axis: [0.0, 0.0, 1.0] }
    joint ankle: fixed { parent: leg, child: foot, xyz: [0.0, 0.0, -0.3] }
    frame sole { link: foot }
"#;

/// [`URDF`] from `l1` down on a floating base (`base` is massless: floated, it would make `H`
/// singular), without the derivative kernels, which the other seeds cover:
/// a floating base's expansion is the most expensive of the seeds).
const URDF_FLOATING: &str = r#"
    #[cogdyn(derivatives = false)]
    pub struct RobotFloating;
    urdf: "PATH";
    root: "l1";
    base: floating;
    frames: [tool];
"#;

const SPATIAL_LOOP: &str = r#"
    pub struct SpatialFourBar;
    spatial;
    param g = 9.81;
    gravity: [0.0, -g, 0.0];
    link crank   { mass: 0.628, inertia: [1.0e-4, 2.2e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
    link coupler { mass: 0.628, inertia: [2.0e-4, 2.3e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
    link rocker  { mass: 0.628, inertia: [3.0e-4, 2.4e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
    joint A: revolute { parent: ground, child: crank, axis: [0.0, 0.0, 1.0] }
    joint B: revolute { parent: crank, child: coupler, xyz: [0.20, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
    joint D: revolute { parent: ground, child: rocker, xyz: [0.20, 0.0, 0.0], axis: [0.0, 0.0, 1.0], active }
    loop C: revolute {
        parent: coupler, child: rocker, xyz: [0.20, 0.0, 0.0], child_xyz: [0.20, 0.0, 0.0],
        axis: [0.0, 0.0, 1.0]
    }
"#;

/// The URDF seed: base, three moving links (revolute, revolute, prismatic), a mimic joint and a
/// massless tool welded by a fixed joint. One element per line (the line shrinker relies on it).
const URDF: &str = r#"<?xml version="1.0"?>
<robot name="fuzz">
  <link name="base"/>
  <link name="l1">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.005"/>
    </inertial>
  </link>
  <link name="l2">
    <inertial>
      <origin xyz="0.1 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.004"/>
    </inertial>
  </link>
  <link name="l3">
    <inertial>
      <mass value="0.2"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <link name="l4">
    <inertial>
      <origin xyz="0 0 0.02"/>
      <mass value="0.1"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>
    </inertial>
  </link>
  <link name="tool">
    <inertial>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/>
    <child link="l1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/>
  </joint>
  <joint name="j2" type="continuous">
    <origin xyz="0 0 0.2"/>
    <parent link="l1"/>
    <child link="l2"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="j3" type="prismatic">
    <origin xyz="0.2 0 0"/>
    <parent link="l2"/>
    <child link="l3"/>
    <axis xyz="1 0 0"/>
  </joint>
  <joint name="j4" type="revolute">
    <origin xyz="0 0 0.05"/>
    <parent link="l3"/>
    <child link="l4"/>
    <axis xyz="0 1 0"/>
    <mimic joint="j2" multiplier="0.5" offset="0.1"/>
  </joint>
  <joint name="weld" type="fixed">
    <origin xyz="0 0 0.05" rpy="0 0 3.14159"/>
    <parent link="l4"/>
    <child link="tool"/>
  </joint>
</robot>
"#;

/// Definitions next to the URDF; `PATH` is replaced by the file's absolute path.
const URDF_PLAIN: &str = r#"pub struct Robot; urdf: "PATH";"#;
const URDF_RICH: &str = r#"
    /// A fuzzed import.
    pub struct Robot;
    urdf: "PATH";
    root: "base";
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
    tips: [tool];
    actuated: [j2, j3];
    lock: { j1: 0.5 };
    frames: [tool, l2];
"#;
/// Next to [`FOUR_BAR_URDF`].
const URDF_LOOP: &str = r#"
    pub struct RobotLoop;
    urdf: "PATH";
    param g = 9.81;
    gravity: [0.0, -g, 0.0];
    actuated: [D];
    loop C: revolute {
        parent: coupler, child: rocker, xyz: [0.20, 0.0, 0.0], child_xyz: [0.20, 0.0, 0.0],
        axis: [0.0, 0.0, 1.0]
    }
"#;

/// The cut tree of the planar four-bar: the fixture `tests/spatial_loops.rs` imports.
const FOUR_BAR_URDF: &str = include_str!("../../tests/fixtures/urdf/four_bar_tree.urdf");

/// What a hand-written case must give.
#[derive(Clone, Copy, PartialEq, Debug)]
enum Expect {
    /// Anything but a panic or a malformed output.
    Any,
    /// A compile error: accepting it would mean generating code from a non-finite or
    /// overflowing value (with the symbolic engine's fault handling: from a 0 put in its place).
    Error,
}

/// Hand-written nasty cases (`PATH` as above).
const NASTY: &[(Expect, &str)] = &[
    (Expect::Error, ""),
    (Expect::Error, ";"),
    (Expect::Error, "pub struct A;"),
    (Expect::Error, "pub struct A; spatial;"),
    (Expect::Error, "pub struct A; urdf: \"\";"),
    (
        Expect::Error,
        "pub struct A; urdf: \"PATH\"; urdf: \"PATH\";",
    ),
    (Expect::Error, "pub struct A; urdf: PATH;"),
    (Expect::Error, "struct"),
    (
        Expect::Any,
        "pub struct r#type; link a { mass: 1.0, inertia: 1.0, cog: [0.0, 0.0] } \
     joint j: revolute { parent: ground, child: a }",
    ),
    (
        Expect::Any,
        "pub struct r#type; spatial; link a { mass: 1.0, inertia: [1.0, 1.0, 1.0] } \
     joint j: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0] }",
    ),
    (
        Expect::Error,
        "pub struct A; spatial; \
     link l1 { mass: 1.0/0.0, inertia: [0.01, 0.01, 0.01], cog: [0.0, 0.0, 0.0] } \
     joint j1: revolute { parent: ground, child: l1, axis: [0.0, 0.0, 1.0] }",
    ),
    (
        Expect::Error,
        "pub struct A; spatial; \
     link l1 { mass: 0.0/0.0, inertia: [0.0/0.0, 1.0/0.0, -1.0/0.0], cog: [1e308 * 10.0, 0.0, 0.0] } \
     joint j1: revolute { parent: ground, child: l1, axis: [0.0, 0.0, 0.0/0.0] }",
    ),
    (
        Expect::Error,
        "pub struct A; spatial; \
     link l1 { mass: 1e-320, inertia: [1e-320, 1e-320, 1e-320] } \
     joint j1: prismatic { parent: ground, child: l1, axis: [1e-320, 0.0, 0.0] }",
    ),
    (
        Expect::Error,
        "pub struct A; \
     link l1 { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] } \
     link l2 { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] } \
     joint th1: revolute { parent: ground, child: l1, active } \
     joint th2: revolute { parent: l1, child: l2, at: [1.0, 0.0], follows: th1/(th1 - th1) }",
    ),
    (
        Expect::Error,
        "pub struct A; \
     link l1 { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] } \
     link l2 { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] } \
     joint th1: revolute { parent: ground, child: l1, active } \
     joint th2: revolute { parent: l1, child: l2, at: [1.0, 0.0], follows: sqrt(-th1 * th1 - 1.0) + 1.0 / (th1 * 0.0) }",
    ),
    (
        Expect::Any,
        "pub struct A; \
     link link1 { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] } \
     link dot_link1 { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] } \
     joint th1: revolute { parent: ground, child: link1, active } \
     joint th2: revolute { parent: link1, child: dot_link1, at: [1.0, 0.0], active }",
    ),
    (
        Expect::Any,
        "pub struct A; spatial; \
     link link1 { mass: 1.0, inertia: [0.1, 0.1, 0.1] } \
     link dot_link1 { mass: 1.0, inertia: [0.1, 0.1, 0.1] } \
     joint th1: revolute { parent: ground, child: link1, axis: [0.0, 0.0, 1.0] } \
     joint dot_th1: revolute { parent: link1, child: dot_link1, axis: [0.0, 1.0, 0.0] } \
     frame link1 { link: dot_link1 }",
    ),
    (
        Expect::Any,
        "pub struct A; param s1 = 1.0; param c12 = 2.0; param q = 0.0; param T = 1.0; \
     link l1 { mass: s1, inertia: c12, cog: [q, T] } \
     link l2 { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] } \
     joint th1: revolute { parent: ground, child: l1, active } \
     joint th2: revolute { parent: l1, child: l2, at: [1.0, 0.0], active }",
    ),
    (
        Expect::Any,
        "pub struct A; spatial; param s1 = 1.0; param self = 2.0; \
     link l1 { mass: s1, inertia: [0.1, 0.1, 0.1] } \
     joint j1: revolute { parent: ground, child: l1, axis: [0.0, 0.0, 1.0] }",
    ),
    (
        Expect::Any,
        "pub struct A; \
     link r#fn { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] } \
     joint r#type: revolute { parent: ground, child: r#fn, active }",
    ),
    (
        Expect::Any,
        "pub struct A; spatial; \
     link r#fn { mass: 1.0, inertia: [0.1, 0.1, 0.1] } \
     joint r#type: revolute { parent: ground, child: r#fn, axis: [0.0, 0.0, 1.0] } \
     frame r#loop { link: r#fn }",
    ),
    (
        Expect::Any,
        "pub struct A; param r#match = 1.0; \
     link l { mass: r#match, inertia: 0.1, cog: [0.5, 0.0], points { r#in: [0.0, 0.0] } } \
     joint j: revolute { parent: ground, child: l, active }",
    ),
    (
        Expect::Error,
        "pub struct A; \
     link l { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] } \
     joint j: revolute { parent: ground, child: l, at: [99999999999999999999, 1e999], angle: 0.0/0.0 }",
    ),
    (
        Expect::Error,
        "pub struct A; \
     link l { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] } \
     joint j: prismatic { parent: ground, child: l, axis: [0.0, 0.0] }",
    ),
    (
        Expect::Error,
        "pub struct A; gravity: [1.0/0.0, 0.0/0.0]; \
     link l { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] } \
     joint j: revolute { parent: ground, child: l }",
    ),
    (
        Expect::Error,
        "pub struct A; \
     link l { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] } \
     joint j: revolute { parent: l, child: l }",
    ),
    (
        Expect::Error,
        "pub struct A; spatial; \
     link a { mass: 1.0, inertia: [0.1, 0.1, 0.1] } \
     link b { mass: 1.0, inertia: [0.1, 0.1, 0.1] } \
     joint ja: revolute { parent: b, child: a, axis: [0.0, 0.0, 1.0] } \
     joint jb: revolute { parent: a, child: b, axis: [0.0, 0.0, 1.0] }",
    ),
    (
        Expect::Error,
        "pub struct A; spatial; \
     link a { mass: 0.0, inertia: [0.0, 0.0, 0.0] } \
     link b { mass: 0.0, inertia: [0.0, 0.0, 0.0] } \
     joint ja: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0] } \
     joint w: fixed { parent: a, child: b }",
    ),
    (
        Expect::Any,
        "pub struct A; spatial; \
     link a { mass: 1.0, inertia: [1.0, 1.0, 5.0] } \
     joint ja: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0] }",
    ),
    (
        Expect::Error,
        "pub struct A; spatial; \
     link a { mass: 1.0, inertia: [1.0, 1.0, 1.0] } \
     joint w: fixed { parent: ground, child: a }",
    ),
    (
        Expect::Error,
        "pub struct A; spatial; \
     link a { mass: 1.0, inertia: [1.0, 1.0, 1.0] } \
     joint ja: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0], active } \
     loop c: revolute { parent: ground, child: a }",
    ),
    (
        Expect::Error,
        "pub struct A; \
     link a { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] } \
     joint ja: revolute { parent: ground, child: a, active } \
     loop c: revolute { parent: ground, child: a } \
     loop c: prismatic { parent: a, child: ground }",
    ),
    (
        Expect::Error,
        "pub struct A; spatial; link a {} joint j: fixed {} frame f {} loop l: spherical {}",
    ),
    (
        Expect::Error,
        "pub struct A; link a {} joint j: revolute {} loop l: revolute {}",
    ),
    // Non-finite or overflowing values that reach code generation.
    (
        Expect::Error,
        "pub struct A; spatial; param g = 0.0/0.0; gravity: [0.0, 0.0, -g]; \
     link l1 { mass: 1.0, inertia: [0.1, 0.1, 0.1] } \
     joint j1: revolute { parent: ground, child: l1, axis: [0.0, 0.0, 1.0] }",
    ),
    (
        Expect::Error,
        "pub struct A; param g = 0.0/0.0; gravity: [0.0, -g]; \
     link l1 { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] } \
     joint j1: revolute { parent: ground, child: l1 }",
    ),
    (
        Expect::Error,
        "pub struct A; urdf: \"PATH\"; param g = 1.0/0.0; gravity: [0.0, 0.0, -g];",
    ),
    (
        Expect::Error,
        "pub struct A; spatial; \
     link l1 { mass: 1.0, inertia: [0.1, 0.1, 1e999] } \
     joint j1: revolute { parent: ground, child: l1, axis: [0.0, 0.0, 1.0] }",
    ),
    (
        Expect::Error,
        "pub struct A; spatial; \
     link l1 { mass: 1.0, inertia: [0.1, 0.1, 0.1], cog: [1e308 * 10.0, 0.0, 0.0] } \
     joint j1: revolute { parent: ground, child: l1, axis: [0.0, 0.0, 1.0] }",
    ),
    (
        Expect::Error,
        "pub struct A; spatial; gravity: [1e308, 0.0, 1e308]; \
     link l1 { mass: 1e308, inertia: [0.1, 0.1, 0.1], cog: [1e308, 0.0, 0.0] } \
     joint j1: revolute { parent: ground, child: l1, xyz: [1e308, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }",
    ),
    (
        Expect::Error,
        "pub struct A; \
     link l1 { mass: 1.0, inertia: 0.1, cog: [1e308, 0.0] } \
     joint j1: revolute { parent: ground, child: l1 }",
    ),
    (
        Expect::Error,
        "pub struct A; gravity: [0.0, -1e308]; \
     link l1 { mass: 1e308, inertia: 1e308, cog: [1e300, 0.0] } \
     joint j1: prismatic { parent: ground, child: l1, at: [1e308, 1e308], axis: [1e308, 0.0] }",
    ),
    (
        Expect::Any,
        "pub struct A; \
     link l1 { mass: 1.0, inertia: 0.1, cog: [0.5, 0.0], points { r#loop: [0.1, 0.0] } } \
     joint j1: revolute { parent: ground, child: l1 }",
    ),
    (Expect::Any, "pub struct r#loop; urdf: \"PATH\";"),
    (
        Expect::Error,
        "pub struct A; urdf: \"PATH\"; root: \"nope\"; tip: \"nope\"; tips: []; actuated: []; \
     lock: { \"j-7\": 0.02, j2: 1.0/0.0 }; frames: [];",
    ),
    (
        Expect::Error,
        "pub struct A; urdf: \"PATH\"; lock: { j2: 0.0 }; actuated: [j4];",
    ),
    (
        Expect::Error,
        "pub struct A; urdf: \"PATH\"; lock: { j1: 0.0, j2: 0.0, j3: 0.0 };",
    ),
    (
        Expect::Error,
        "pub struct A; urdf: \"PATH\"; link extra { mass: 1.0, inertia: [1.0, 1.0, 1.0] }",
    ),
    (
        Expect::Error,
        "pub struct A; urdf: \"PATH\"; \
     loop c: revolute { parent: l4, child: tool, axis: [0.0, 0.0, 1.0] }",
    ),
];

/// Deeply nested or very long values, `depth` levels (`COGDYN_FUZZ_DEPTH`, default 64).
fn deep_cases(depth: usize) -> Vec<String> {
    let arm = |value: &str| {
        format!(
            "pub struct Deep; link l1 {{ mass: {value}, inertia: 0.1, cog: [0.5, 0.0] }} \
             joint j1: revolute {{ parent: ground, child: l1 }}"
        )
    };
    let spatial = |value: &str| {
        format!(
            "pub struct Deep; spatial; link l1 {{ mass: {value}, inertia: [0.1, 0.1, 0.1] }} \
             joint j1: revolute {{ parent: ground, child: l1, axis: [0.0, 0.0, 1.0] }}"
        )
    };
    let parens = format!("{}1.0{}", "(".repeat(depth), ")".repeat(depth));
    let minus = format!("{}1.0", "- -".repeat(depth / 2 + 1));
    let sum = vec!["1.0"; depth * 4].join(" + ");
    let calls = format!("{}1.0{}", "sqrt(".repeat(depth), ")".repeat(depth));
    let follows = format!(
        "pub struct Deep; link l1 {{ mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] }} \
         link l2 {{ mass: 1.0, inertia: 0.1, cog: [0.5, 0.0] }} \
         joint th1: revolute {{ parent: ground, child: l1, active }} \
         joint th2: revolute {{ parent: l1, child: l2, follows: {} }}",
        vec!["sin(th1)"; depth].join(" * ")
    );
    let groups = format!(
        "pub struct Deep; {}{}",
        "{".repeat(depth),
        "}".repeat(depth)
    );
    vec![
        arm(&parens),
        arm(&minus),
        arm(&sum),
        arm(&calls),
        spatial(&parens),
        spatial(&sum),
        follows,
        groups,
    ]
}

/// Hand-written URDF cases: (expectation, definition, file).
const NASTY_URDF: &[(Expect, &str, &str)] = &[
    // Zero-mass links (with <inertial>) welded together: the merged body has no mass.
    (
        Expect::Error,
        URDF_PLAIN,
        r#"<robot name="z">
  <link name="base"/>
  <link name="a"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="b"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="j" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/></joint>
  <joint name="w" type="fixed"><parent link="a"/><child link="b"/></joint>
</robot>"#,
    ),
    // A zero-mass link welded to one without <inertial>.
    (
        Expect::Error,
        URDF_PLAIN,
        r#"<robot name="z">
  <link name="base"/>
  <link name="a"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="b"/>
  <joint name="j" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/></joint>
  <joint name="w" type="fixed"><parent link="a"/><child link="b"/></joint>
</robot>"#,
    ),
    // Subnormal masses welded together.
    (
        Expect::Error,
        URDF_PLAIN,
        r#"<robot name="z">
  <link name="base"/>
  <link name="a"><inertial><mass value="1e-320"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="b"><inertial><mass value="1e-320"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="j" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/></joint>
  <joint name="w" type="fixed"><parent link="a"/><child link="b"/></joint>
</robot>"#,
    ),
    // Every moving link massless (no <inertial>), welded tool.
    (
        Expect::Error,
        URDF_PLAIN,
        r#"<robot name="z">
  <link name="base"/><link name="a"/><link name="b"/><link name="c"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/></joint>
  <joint name="j2" type="prismatic"><parent link="a"/><child link="b"/><axis xyz="1 0 0"/></joint>
  <joint name="w" type="fixed"><parent link="b"/><child link="c"/></joint>
</robot>"#,
    ),
    // A joint whose child is its parent; a cycle of two joints.
    (
        Expect::Error,
        URDF_PLAIN,
        r#"<robot name="z">
  <link name="base"/>
  <link name="a"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="b"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="self" type="revolute"><parent link="a"/><child link="a"/><axis xyz="0 0 1"/></joint>
  <joint name="ab" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>
  <joint name="ba" type="revolute"><parent link="b"/><child link="a"/><axis xyz="0 0 1"/></joint>
</robot>"#,
    ),
    // Duplicate names, a floating joint, non-finite and negative values.
    (
        Expect::Error,
        URDF_PLAIN,
        r#"<robot name="z">
  <link name="base"/>
  <link name="a"><inertial><mass value="-1"/><inertia ixx="nan" ixy="0" ixz="0" iyy="inf" iyz="0" izz="1e999"/></inertial></link>
  <link name="a"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="j" type="floating"><parent link="base"/><child link="a"/></joint>
  <joint name="j" type="revolute"><origin xyz="nan 0 0" rpy="inf 0 0"/><parent link="base"/><child link="a"/><axis xyz="0 0 0"/></joint>
</robot>"#,
    ),
    // Mimic chains: a mimic of a mimic, a mimic of itself, a mimic of a fixed joint, huge factors.
    (
        Expect::Error,
        URDF_PLAIN,
        r#"<robot name="z">
  <link name="base"/>
  <link name="a"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="b"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="c"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/><mimic joint="j2"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/><mimic joint="j1" multiplier="1e308"/></joint>
  <joint name="j3" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/><mimic joint="j3"/></joint>
</robot>"#,
    ),
    (
        Expect::Error,
        URDF_PLAIN,
        r#"<robot name="z">
  <link name="base"/>
  <link name="a"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="b"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/><mimic joint="j1" multiplier="1e308" offset="1e308"/></joint>
</robot>"#,
    ),
    // Not XML, or not a robot.
    (Expect::Error, URDF_PLAIN, ""),
    (Expect::Error, URDF_PLAIN, "<robot"),
    (
        Expect::Error,
        URDF_PLAIN,
        "<?xml version=\"1.0\"?><robot name=\"x\"></robot>",
    ),
    (
        Expect::Error,
        URDF_PLAIN,
        "<robot name=\"x\"><link name=\"a\"/></robot><robot/>",
    ),
    (
        Expect::Error,
        URDF_PLAIN,
        "<robot name=\"x\"><link name=\"&bogus;\"/><link name=\"a&#0;\"/></robot>",
    ),
    (
        Expect::Error,
        URDF_PLAIN,
        "\u{feff}<robot name=\"x\"><link name=\"a\"/><!-- unterminated",
    ),
];

/// Number replacements (each parsed as tokens and respanned to the replaced literal).
const NUMBERS: &[&str] = &[
    "0",
    "0.0",
    "-1",
    "-1.0",
    "1e308",
    "1.0/0.0",
    "0.0/0.0",
    "-0.0",
    "1e-320",
    "99999999999999999999",
    "99999999999999999999.0",
    "1e999",
    "-1e308 * 10.0",
    "sqrt(-1.0)",
    "atan2(0.0, 0.0)",
    "PI / 0.0",
    "1u8",
    "1f32",
    "0x10",
    "1_000.0",
    "\"1.0\"",
    "true",
    "'c'",
    "g",
    "-g",
    "g / 0.0",
];

/// [`NUMBERS`] whose value is not finite in any context they are spliced into (`x / 1.0/0.0`
/// is `(x / 1.0) / 0.0`; `PI / 1e999` would be 0), with the seeds' parameter values.
const NON_FINITE: &[&str] = &["1.0/0.0", "0.0/0.0", "sqrt(-1.0)", "PI / 0.0", "g / 0.0"];

/// Identifier replacements.
const IDENTS: &[&str] = &[
    "r#type",
    "r#loop",
    "r#fn",
    "r#match",
    "s1",
    "c12",
    "q1",
    "q",
    "qd",
    "th1",
    "dth1",
    "self",
    "Self",
    "T",
    "new",
    "_",
    "crate",
    "super",
    "fn",
    "impl",
    "core",
    "f64",
    "DOF",
    "PI",
    "sin",
    "tau",
    "θ1",
    "link1",
    "dot_link1",
    "ground",
    "spatial",
    "urdf",
    "param",
    "loop",
    "joint",
];

/// Joint kinds and `ground`, swapped for each other.
const KEYWORDS: &[&str] = &[
    "revolute",
    "prismatic",
    "fixed",
    "ground",
    "spherical",
    "continuous",
    "floating",
];

/// Foreign tokens, replacing or inserted next to any token.
const FOREIGN: &[&str] = &[
    ";",
    ",",
    ":",
    "::",
    "-",
    "+",
    "*",
    "/",
    "#",
    "!",
    "=",
    "..",
    "&",
    "@",
    "[]",
    "{}",
    "()",
    "\"s\"",
    "b\"x\"",
    "'a",
    "1",
    "1.0",
    "PI",
    "sin(1.0)",
    "f(1.0)",
    "[1.0; 3]",
    "x.y",
    "::core::f64::NAN",
    "active",
    "independent",
    "spatial;",
    "#[doc = \"x\"]",
];

// ---------------------------------------------------------------------------------------------
// Random numbers

/// SplitMix64.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        assert!(n > 0);
        (self.next() % n as u64) as usize
    }

    fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }

    fn chance(&mut self, percent: u64) -> bool {
        self.next() % 100 < percent
    }
}

// ---------------------------------------------------------------------------------------------
// Token trees

#[derive(Clone)]
enum Node {
    Tok(TokenTree),
    Group(Delimiter, Span, Vec<Node>),
}

fn to_nodes(ts: TokenStream) -> Vec<Node> {
    ts.into_iter()
        .map(|t| match t {
            TokenTree::Group(g) => Node::Group(g.delimiter(), g.span(), to_nodes(g.stream())),
            t => Node::Tok(t),
        })
        .collect()
}

fn to_stream(ns: &[Node]) -> TokenStream {
    ns.iter()
        .map(|n| match n {
            Node::Tok(t) => t.clone(),
            Node::Group(d, s, c) => {
                let mut g = Group::new(*d, to_stream(c));
                g.set_span(*s);
                TokenTree::Group(g)
            }
        })
        .collect()
}

fn count_nodes(ns: &[Node]) -> usize {
    ns.iter()
        .map(|n| match n {
            Node::Tok(_) => 1,
            Node::Group(_, _, c) => 1 + count_nodes(c),
        })
        .sum()
}

fn parse_tokens(s: &str) -> TokenStream {
    s.parse()
        .unwrap_or_else(|e| panic!("fuzz snippet `{s}` is not tokens: {e}"))
}

/// Snippet tokens with every span replaced by `span` (so that errors on them still point into
/// the input).
fn respanned(s: &str, span: Span) -> Vec<Node> {
    fn go(ns: &mut [Node], span: Span) {
        for n in ns {
            match n {
                Node::Tok(t) => t.set_span(span),
                Node::Group(_, s, c) => {
                    *s = span;
                    go(c, span);
                }
            }
        }
    }
    let mut ns = to_nodes(parse_tokens(s));
    go(&mut ns, span);
    ns
}

/// Every node position (preorder), as a path of indices.
fn all_paths(ns: &[Node], prefix: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
    for (i, n) in ns.iter().enumerate() {
        prefix.push(i);
        out.push(prefix.clone());
        if let Node::Group(_, _, c) = n {
            all_paths(c, prefix, out);
        }
        prefix.pop();
    }
}

/// The vector holding the node at `path` (its last index is the position in it).
fn holder<'a>(ns: &'a mut Vec<Node>, path: &[usize]) -> &'a mut Vec<Node> {
    match path {
        [] | [_] => ns,
        [first, rest @ ..] => match &mut ns[*first] {
            Node::Group(_, _, c) => holder(c, rest),
            Node::Tok(_) => unreachable!("paths go through groups"),
        },
    }
}

fn node_at<'a>(ns: &'a [Node], path: &[usize]) -> &'a Node {
    let (first, rest) = path.split_first().expect("non-empty path");
    match (&ns[*first], rest) {
        (n, []) => n,
        (Node::Group(_, _, c), rest) => node_at(c, rest),
        (Node::Tok(_), _) => unreachable!("paths go through groups"),
    }
}

fn node_span(n: &Node) -> Span {
    match n {
        Node::Tok(t) => t.span(),
        Node::Group(_, s, _) => *s,
    }
}

fn is_number(n: &Node) -> bool {
    matches!(n, Node::Tok(TokenTree::Literal(l))
        if l.to_string().starts_with(|c: char| c.is_ascii_digit()))
}

fn ident_text(n: &Node) -> Option<String> {
    match n {
        Node::Tok(TokenTree::Ident(i)) => Some(i.to_string()),
        _ => None,
    }
}

/// Top-level items: index ranges ending after a `;` or a `{…}` group.
fn items(ns: &[Node]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = 0;
    for (i, n) in ns.iter().enumerate() {
        let end = match n {
            Node::Tok(TokenTree::Punct(p)) => p.as_char() == ';',
            Node::Group(Delimiter::Brace, _, _) => {
                !matches!(ns.get(i + 1), Some(Node::Tok(TokenTree::Punct(p))) if p.as_char() == ';')
            }
            _ => false,
        };
        if end {
            out.push((start, i + 1));
            start = i + 1;
        }
    }
    if start < ns.len() {
        out.push((start, ns.len()));
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Mutations

/// Applies one random mutation to `ns`; returns a short description.
fn mutate_tokens(ns: &mut Vec<Node>, rng: &mut Rng) -> String {
    let mut paths = Vec::new();
    all_paths(ns, &mut Vec::new(), &mut paths);
    if paths.is_empty() {
        let foreign: &str = rng.pick::<&str>(FOREIGN);
        let ins = respanned(foreign, Span::call_site());
        ns.extend(ins);
        return "insert into empty".into();
    }
    let select = |pred: &dyn Fn(&Node) -> bool, ns: &[Node]| -> Vec<Vec<usize>> {
        paths
            .iter()
            .filter(|p| pred(node_at(ns, p)))
            .cloned()
            .collect()
    };
    // Weighted choice of the operator; operators without a target fall back to deletion.
    let op = rng.below(100);
    let replace = |ns: &mut Vec<Node>, path: &[usize], with: Vec<Node>| {
        let i = *path.last().unwrap();
        let h = holder(ns, path);
        h.splice(i..i + 1, with);
    };
    match op {
        0..=13 => {
            let p = rng.pick(&paths).clone();
            let i = *p.last().unwrap();
            holder(ns, &p).remove(i);
            "delete".into()
        }
        14..=21 => {
            let p = rng.pick(&paths).clone();
            let i = *p.last().unwrap();
            let h = holder(ns, &p);
            let n = h[i].clone();
            h.insert(i, n);
            "duplicate".into()
        }
        22..=28 => {
            let p = rng.pick(&paths).clone();
            let i = *p.last().unwrap();
            let h = holder(ns, &p);
            if i + 1 < h.len() {
                h.swap(i, i + 1);
            } else if i > 0 {
                h.swap(i - 1, i);
            }
            "swap".into()
        }
        29..=33 => {
            let groups = select(&|n| matches!(n, Node::Group(..)), ns);
            if let Some(p) = (!groups.is_empty()).then(|| rng.pick(&groups).clone()) {
                let i = *p.last().unwrap();
                if let Node::Group(_, _, c) = &mut holder(ns, &p)[i] {
                    c.clear();
                }
                "empty group".into()
            } else {
                "no group".into()
            }
        }
        34..=53 => {
            let nums = select(&is_number, ns);
            if nums.is_empty() {
                return "no number".into();
            }
            let p = rng.pick(&nums).clone();
            let with = *rng.pick(NUMBERS);
            let span = node_span(node_at(ns, &p));
            replace(ns, &p, respanned(with, span));
            format!("number -> {with}")
        }
        54..=65 => {
            let ids = select(&|n| ident_text(n).is_some(), ns);
            if ids.is_empty() {
                return "no ident".into();
            }
            let pool: Vec<String> = ids
                .iter()
                .filter_map(|p| ident_text(node_at(ns, p)))
                .collect();
            let p = rng.pick(&ids).clone();
            let with = rng.pick(&pool).clone();
            if ident_text(node_at(ns, &p)).as_deref() == Some(with.as_str()) {
                return "no change".into();
            }
            let span = node_span(node_at(ns, &p));
            replace(ns, &p, respanned(&with, span));
            format!("reuse name {with}")
        }
        66..=73 => {
            let kws = select(
                &|n| ident_text(n).is_some_and(|t| KEYWORDS.contains(&t.as_str())),
                ns,
            );
            if kws.is_empty() {
                return "no keyword".into();
            }
            let p = rng.pick(&kws).clone();
            let with = *rng.pick(KEYWORDS);
            let span = node_span(node_at(ns, &p));
            replace(ns, &p, respanned(with, span));
            format!("keyword -> {with}")
        }
        74..=83 => {
            let ids = select(&|n| ident_text(n).is_some(), ns);
            if ids.is_empty() {
                return "no ident".into();
            }
            let p = rng.pick(&ids).clone();
            let with = *rng.pick(IDENTS);
            let span = node_span(node_at(ns, &p));
            replace(ns, &p, respanned(with, span));
            format!("ident -> {with}")
        }
        84..=89 => {
            let p = rng.pick(&paths).clone();
            let with = *rng.pick(FOREIGN);
            let span = node_span(node_at(ns, &p));
            if rng.chance(50) {
                replace(ns, &p, respanned(with, span));
                format!("replace by {with}")
            } else {
                let i = *p.last().unwrap();
                let h = holder(ns, &p);
                let at = i + rng.below(2);
                h.splice(at..at, respanned(with, span));
                format!("insert {with}")
            }
        }
        _ => {
            // Whole top-level items: delete, duplicate, or move one to another place.
            let its = items(ns);
            let (a, b) = *rng.pick(&its);
            let item: Vec<Node> = ns[a..b].to_vec();
            match rng.below(3) {
                0 => {
                    ns.drain(a..b);
                    "delete item".into()
                }
                1 => {
                    ns.splice(b..b, item);
                    "duplicate item".into()
                }
                _ => {
                    ns.drain(a..b);
                    let its = items(ns);
                    let at = if its.is_empty() { 0 } else { rng.pick(&its).0 };
                    ns.splice(at..at, item);
                    "move item".into()
                }
            }
        }
    }
}

/// Attribute values of an XML text: (key, value start, value end), by scanning for `="`.
fn xml_attrs(text: &str) -> Vec<(String, usize, usize)> {
    let mut out = Vec::new();
    let bytes = text.as_bytes();
    let mut from = 0;
    while let Some(k) = text[from..].find("=\"") {
        let eq = from + k;
        let vs = eq + 2;
        let Some(len) = text[vs..].find('"') else {
            break;
        };
        let mut ks = eq;
        while ks > 0 && (bytes[ks - 1].is_ascii_alphanumeric() || bytes[ks - 1] == b'_') {
            ks -= 1;
        }
        out.push((text[ks..eq].to_string(), vs, vs + len));
        from = vs + len + 1;
    }
    out
}

const URDF_VALUES: &[&str] = &[
    "0",
    "-1",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e999",
    "1e-320",
    "-0",
    "",
    " ",
    "x",
    "1,0",
    "0 0",
    "1 2 3 4",
    "0 0 nan",
    "1e308 1e308 1e308",
    "floating",
    "base",
    "l1",
    "j2",
    "&amp;",
    "&bogus;",
    "&#0;",
];

const XML_GARBAGE: &[&str] = &[
    "<",
    ">",
    "/>",
    "</link>",
    "</joint>",
    "<link name=\"z\">",
    "<!--",
    "-->",
    "<?xml?>",
    "<![CDATA[",
    "]]>",
    "&",
    "\"",
    "=",
    "<robot name=\"again\">",
    "</robot>",
    "\u{0}",
    "é",
];

/// Applies one random text mutation to a URDF.
fn mutate_urdf(text: &mut String, rng: &mut Rng) -> String {
    let lines: Vec<String> = text.lines().map(str::to_string).collect();
    let attrs = xml_attrs(text);
    let set_attr = |text: &mut String, (_, a, b): &(String, usize, usize), v: &str| {
        text.replace_range(*a..*b, v);
    };
    let attr_of = |key: &str| -> Vec<(String, usize, usize)> {
        attrs.iter().filter(|(k, _, _)| k == key).cloned().collect()
    };
    let names_of = |tag: &str| -> Vec<String> {
        lines
            .iter()
            .filter(|l| l.trim_start().starts_with(&format!("<{tag} ")))
            .flat_map(|l| xml_attrs(l).into_iter().map(move |a| (a, l.clone())))
            .filter(|((k, _, _), _)| k == "name")
            .map(|((_, a, b), l)| l[a..b].to_string())
            .collect()
    };
    let op = rng.below(100);
    match op {
        0..=9 if !lines.is_empty() => {
            let i = rng.below(lines.len());
            let mut ls = lines.clone();
            ls.remove(i);
            *text = ls.join("\n");
            "delete line".into()
        }
        10..=15 if !lines.is_empty() => {
            let i = rng.below(lines.len());
            let mut ls = lines.clone();
            ls.insert(i, lines[i].clone());
            *text = ls.join("\n");
            "duplicate line".into()
        }
        16..=23 => {
            // Break a tag: delete one of `<`, `>`, `/`, `"`, `=`.
            let spots: Vec<usize> = text
                .char_indices()
                .filter(|(_, c)| "<>/\"=".contains(*c))
                .map(|(i, _)| i)
                .collect();
            if spots.is_empty() {
                return "no tag".into();
            }
            let i = *rng.pick(&spots);
            text.remove(i);
            "break tag".into()
        }
        24..=27 => {
            let cut: Vec<usize> = text.char_indices().map(|(i, _)| i).collect();
            if cut.is_empty() {
                return "empty".into();
            }
            let i = *rng.pick(&cut);
            text.truncate(i);
            "truncate".into()
        }
        28..=37 if !attrs.is_empty() => {
            // Remove an attribute (` key="value"`).
            let (k, a, b) = rng.pick(&attrs).clone();
            let start = a - 2 - k.len();
            let start = if start > 0 && text.as_bytes()[start - 1] == b' ' {
                start - 1
            } else {
                start
            };
            text.replace_range(start..b + 1, "");
            format!("remove attribute {k}")
        }
        38..=55 if !attrs.is_empty() => {
            let at = rng.pick(&attrs).clone();
            let v = *rng.pick(URDF_VALUES);
            set_attr(text, &at, v);
            format!("{} = {v:?}", at.0)
        }
        56..=63 => {
            let masses: Vec<_> = attr_of("value");
            if masses.is_empty() {
                return "no mass".into();
            }
            let at = rng.pick(&masses).clone();
            let v = *rng.pick(&["0", "0.0", "-1", "-0", "1e-320", "nan", "inf", "1e999"]);
            set_attr(text, &at, v);
            format!("mass = {v}")
        }
        64..=70 => {
            // A child or parent link replaced by another link (self-loops, cycles, unknowns).
            let mut ends = attr_of("link");
            ends.retain(|(_, a, _)| !text[..*a].ends_with("mimic joint=\""));
            if ends.is_empty() {
                return "no parent/child".into();
            }
            let at = rng.pick(&ends).clone();
            let mut links = names_of("link");
            links.push("nowhere".into());
            let v = rng.pick(&links).clone();
            set_attr(text, &at, &v);
            format!("link ref = {v}")
        }
        71..=77 => {
            // Duplicate names: a link or joint named like another.
            let names = attr_of("name");
            if names.is_empty() {
                return "no name".into();
            }
            let at = rng.pick(&names).clone();
            let mut pool = names_of("link");
            pool.extend(names_of("joint"));
            if pool.is_empty() {
                return "no name".into();
            }
            let v = rng.pick(&pool).clone();
            set_attr(text, &at, &v);
            format!("name = {v}")
        }
        78..=84 => {
            let types = attr_of("type");
            if types.is_empty() {
                return "no type".into();
            }
            let at = rng.pick(&types).clone();
            let v = *rng.pick(&[
                "floating",
                "planar",
                "fixed",
                "continuous",
                "revolute",
                "prismatic",
                "spherical",
                "",
            ]);
            set_attr(text, &at, v);
            format!("type = {v}")
        }
        85..=90 => {
            // The mimic: its master replaced (itself, a fixed joint, unknown), or bad factors.
            let mimic: Vec<_> = attrs
                .iter()
                .filter(|(k, a, _)| {
                    k == "multiplier"
                        || k == "offset"
                        || (k == "joint" && text[..*a].ends_with("mimic joint=\""))
                })
                .cloned()
                .collect();
            if mimic.is_empty() {
                return "no mimic".into();
            }
            let at = rng.pick(&mimic).clone();
            let v = if at.0 == "joint" {
                *rng.pick(&["j4", "weld", "j1", "j3", "nope", ""])
            } else {
                *rng.pick(&["0", "-1", "nan", "inf", "1e308", "x"])
            };
            set_attr(text, &at, v);
            format!("mimic {} = {v}", at.0)
        }
        _ => {
            let spots: Vec<usize> = text.char_indices().map(|(i, _)| i).collect();
            let i = if spots.is_empty() {
                0
            } else {
                *rng.pick(&spots)
            };
            let g = *rng.pick(XML_GARBAGE);
            text.insert_str(i, g);
            format!("insert {g:?}")
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Running one case

/// What a panic left behind (filled in by the hook).
#[derive(Clone, Debug)]
struct PanicInfo {
    message: String,
    /// Where `panic!` ran (may be inside a dependency, e.g. proc-macro2's `Ident::new`).
    site: String,
    /// The first backtrace frame in this crate (not this file): `function @ file:line`.
    origin: String,
}

impl PanicInfo {
    /// The key panics are deduplicated by.
    fn key(&self) -> String {
        let msg: String = self
            .message
            .chars()
            .filter(|c| !c.is_ascii_digit())
            .take(60)
            .collect();
        // The panic site and where the failing helper was entered (different callers of one
        // helper are different bugs).
        format!("{} | {} | {msg}", self.site, self.entry())
    }

    /// The first frame of this crate outside the panic site's file and the symbolic engine
    /// (`sym/`): the phase that handed the helper a bad value.
    fn entry(&self) -> &str {
        let site_file = self
            .site
            .rsplit_once(':')
            .map_or(self.site.as_str(), |x| x.0);
        let frames: Vec<&str> = self.origin.split(" <- ").collect();
        frames
            .iter()
            .find(|f| !f.contains(site_file) && !f.contains("cogdyn-macros/src/sym/"))
            .or(frames.first())
            .copied()
            .unwrap_or("")
    }

    /// The innermost frame, the entry frame and its caller.
    fn short_origin(&self) -> String {
        let frames: Vec<&str> = self.origin.split(" <- ").collect();
        let entry = self.entry();
        let k = frames.iter().position(|f| *f == entry).unwrap_or(0);
        let mut shown: Vec<&str> = vec![frames[0]];
        if k > 1 {
            shown.push("…");
        }
        shown.extend(frames.iter().skip(k.max(1)).take(2));
        shown.join(" <- ")
    }
}

thread_local! {
    static FUZZING: RefCell<bool> = const { RefCell::new(false) };
    static LAST_PANIC: RefCell<Option<PanicInfo>> = const { RefCell::new(None) };
}

type Hook = Box<dyn Fn(&panic::PanicHookInfo<'_>) + Sync + Send + 'static>;

/// Installs a hook that records panics of the fuzzing thread silently (other threads keep the
/// previous hook); dropping the guard restores the previous hook.
struct HookGuard {
    prev: Arc<Hook>,
}

impl HookGuard {
    fn install() -> Self {
        let prev: Arc<Hook> = Arc::new(panic::take_hook());
        let inner = Arc::clone(&prev);
        panic::set_hook(Box::new(move |info| {
            if !FUZZING.with(|f| *f.borrow()) {
                return inner(info);
            }
            let message = if let Some(s) = info.payload().downcast_ref::<&str>() {
                (*s).to_string()
            } else if let Some(s) = info.payload().downcast_ref::<String>() {
                s.clone()
            } else {
                "<non-string payload>".to_string()
            };
            let site = info
                .location()
                .map(|l| format!("{}:{}", short_path(l.file()), l.line()))
                .unwrap_or_default();
            let origin = origin_frame().unwrap_or_else(|| site.clone());
            LAST_PANIC.with(|p| {
                *p.borrow_mut() = Some(PanicInfo {
                    message,
                    site,
                    origin,
                })
            });
        }));
        HookGuard { prev }
    }
}

impl Drop for HookGuard {
    fn drop(&mut self) {
        let _ = panic::take_hook();
        let prev = Arc::clone(&self.prev);
        panic::set_hook(Box::new(move |info| prev(info)));
    }
}

fn short_path(file: &str) -> String {
    for marker in ["cogdyn-macros/src/", "/registry/src/", "/library/"] {
        if let Some(i) = file.find(marker) {
            let rest = &file[i + marker.len()..];
            return match marker {
                "cogdyn-macros/src/" => format!("cogdyn-macros/src/{rest}"),
                "/registry/src/" => rest.split_once('/').map_or(rest, |x| x.1).to_string(),
                _ => format!("std/{rest}"),
            };
        }
    }
    file.to_string()
}

/// The innermost frames of the current backtrace in this crate's sources (this file excluded),
/// innermost first: `function @ file:line`, joined by ` <- `.
fn origin_frame() -> Option<String> {
    let bt = std::backtrace::Backtrace::force_capture().to_string();
    let mut function = "";
    let mut frames = Vec::new();
    for line in bt.lines() {
        let t = line.trim();
        if let Some(loc) = t.strip_prefix("at ") {
            // Paths of this crate are `./src/…` (relative to the package) or absolute.
            let loc = match loc.strip_prefix("./src/") {
                Some(rest) => format!("cogdyn-macros/src/{rest}"),
                None if loc.contains("cogdyn-macros/src/") => short_path(loc),
                None => continue,
            };
            // The hook's own frames come first, the harness's after the macro's.
            if loc.contains("fuzz_tests.rs") {
                if frames.is_empty() {
                    continue;
                }
                break;
            }
            let loc = loc.rsplit_once(':').map_or(loc.as_str(), |x| x.0);
            let function = function.rsplit_once("::h").map_or(function, |x| x.0);
            let function = function.strip_prefix("cogdyn_macros::").unwrap_or(function);
            frames.push(format!("{function} @ {loc}"));
            if frames.len() == 12 {
                break;
            }
        } else if let Some((_, f)) = t.split_once(": ") {
            function = f;
        }
    }
    (!frames.is_empty()).then(|| frames.join(" <- "))
}

/// Where an error's span points (known with proc-macro2's `span-locations` only).
#[derive(Clone, Copy, PartialEq, Debug)]
enum Place {
    Unknown,
    /// At a token of the input.
    Input,
    /// `Span::call_site()`: in rustc, the whole macro invocation.
    CallSite,
    /// Tokens the macro made itself (in rustc: the call site too).
    Elsewhere,
}

enum Outcome {
    Accepted,
    Errors(Vec<(String, Place)>),
    Malformed(String),
    Panicked(PanicInfo),
}

/// The byte range of a fallback span, when proc-macro2 tracks locations (`bytes(lo..hi)`).
fn span_range(s: Span) -> Option<(u32, u32)> {
    let d = format!("{s:?}");
    let inner = d.strip_prefix("bytes(")?.strip_suffix(')')?;
    let (a, b) = inner.split_once("..")?;
    Some((a.parse().ok()?, b.parse().ok()?))
}

fn input_range(ts: &TokenStream) -> Option<(u32, u32)> {
    let mut r: Option<(u32, u32)> = None;
    fn go(ts: &TokenStream, r: &mut Option<(u32, u32)>) {
        for t in ts.clone() {
            if let Some((a, b)) = span_range(t.span())
                && (a != 0 || b != 0)
            {
                *r = Some(r.map_or((a, b), |(x, y)| (x.min(a), y.max(b))));
            }
            if let TokenTree::Group(g) = t {
                go(&g.stream(), r);
            }
        }
    }
    go(ts, &mut r);
    r
}

/// Finds the `compile_error! { "…" }` invocations in `out`: their messages, or what is wrong.
fn compile_errors(
    out: &TokenStream,
    input: Option<(u32, u32)>,
    errors: &mut Vec<(String, Place)>,
) -> Result<(), String> {
    let toks: Vec<TokenTree> = out.clone().into_iter().collect();
    for (i, t) in toks.iter().enumerate() {
        match t {
            TokenTree::Ident(id) if id == "compile_error" => {
                let bang =
                    matches!(toks.get(i + 1), Some(TokenTree::Punct(p)) if p.as_char() == '!');
                let Some(TokenTree::Group(g)) = toks.get(i + 2).filter(|_| bang) else {
                    return Err("`compile_error` not followed by `! {…}`".into());
                };
                let inner: Vec<TokenTree> = g.stream().into_iter().collect();
                let [TokenTree::Literal(lit)] = inner.as_slice() else {
                    return Err(format!("compile_error! with arguments `{}`", g.stream()));
                };
                let text = lit.to_string();
                if !text.starts_with('"') || text.len() < 3 {
                    return Err(format!(
                        "compile_error! with an empty or non-string message {text}"
                    ));
                }
                let place = match (span_range(id.span()), input) {
                    (Some((0, 0)), _) => Place::CallSite,
                    (Some((a, b)), Some((lo, hi))) if a >= lo && b <= hi => Place::Input,
                    (Some(_), _) => Place::Elsewhere,
                    (None, _) => Place::Unknown,
                };
                errors.push((text, place));
            }
            TokenTree::Group(g) => compile_errors(&g.stream(), input, errors)?,
            _ => {}
        }
    }
    Ok(())
}

#[derive(Default)]
struct Runner {
    parsed_accepted: usize,
    /// Time in `expand`, and in checking its outputs.
    expand_time: Duration,
    check_time: Duration,
}

impl Runner {
    fn run(&mut self, input: &TokenStream) -> (Outcome, Duration) {
        let start = Instant::now();
        LAST_PANIC.with(|p| p.borrow_mut().take());
        FUZZING.with(|f| *f.borrow_mut() = true);
        let result = panic::catch_unwind(AssertUnwindSafe(|| crate::expand(input.clone())));
        FUZZING.with(|f| *f.borrow_mut() = false);
        let elapsed = start.elapsed();
        self.expand_time += elapsed;
        let out = match result {
            Ok(out) => out,
            Err(_) => {
                let info = LAST_PANIC
                    .with(|p| p.borrow_mut().take())
                    .unwrap_or(PanicInfo {
                        message: "<no hook record>".into(),
                        site: String::new(),
                        origin: String::new(),
                    });
                return (Outcome::Panicked(info), start.elapsed());
            }
        };
        let checked = Instant::now();
        let outcome = self.check(input, out);
        self.check_time += checked.elapsed();
        (outcome, start.elapsed())
    }

    /// Classifies an output: accepted code, compile errors, or neither.
    fn check(&mut self, input: &TokenStream, out: TokenStream) -> Outcome {
        let mut errors = Vec::new();
        if let Err(e) = compile_errors(&out, input_range(input), &mut errors) {
            return Outcome::Malformed(e);
        }
        if errors.is_empty() {
            if self.parsed_accepted >= MAX_PARSED_ACCEPTED {
                return Outcome::Accepted;
            }
            self.parsed_accepted += 1;
        }
        match syn::parse2::<syn::File>(out) {
            Err(e) if errors.is_empty() => {
                Outcome::Malformed(format!("accepted code does not parse as a Rust file: {e}"))
            }
            Err(e) => {
                Outcome::Malformed(format!("error output does not parse as a Rust file: {e}"))
            }
            Ok(_) if errors.is_empty() => Outcome::Accepted,
            Ok(_) => Outcome::Errors(errors),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Cases

#[derive(Clone)]
struct Case {
    label: String,
    tokens: Vec<Node>,
    /// The URDF text written to `PATH` (the same path each time for this case).
    urdf: Option<(PathBuf, String)>,
    /// Why the case must be a compile error (`None`: it may be accepted).
    must_fail: Option<&'static str>,
}

impl Case {
    fn write_urdf(&self) {
        if let Some((path, text)) = &self.urdf {
            std::fs::write(path, text).expect("write fuzz URDF");
        }
    }

    fn describe(&self) -> String {
        let mut s = format!(
            "[{}]\n    cog_mechanism! {{ {} }}",
            self.label,
            to_stream(&self.tokens)
        );
        if let Some((path, text)) = &self.urdf {
            let _ = write!(s, "\n    with {}:\n", path.display());
            for l in text.lines() {
                let _ = writeln!(s, "      {l}");
            }
        }
        s
    }
}

/// Tokens of a definition with `PATH` replaced by `path`.
fn definition(src: &str, path: &Path) -> Vec<Node> {
    let src = src.replace("PATH", &path.display().to_string().replace('\\', "/"));
    to_nodes(parse_tokens(&src))
}

#[derive(Default)]
struct Stats {
    cases: usize,
    accepted: usize,
    errors: usize,
    malformed: Vec<(String, String)>,
    panics: Vec<(PanicInfo, Case)>,
    slowest: Vec<(Duration, String)>,
    seed_failures: Vec<String>,
    /// Per seed: cases, accepted, errors, malformed, panics.
    per_seed: Vec<(&'static str, [usize; 5])>,
    /// Errors not at a token of the input (with `span-locations`): message, count, a case.
    /// Whether it is syn's end-of-input error (the only one allowed at the call site).
    unplaced: Vec<(String, usize, bool, String)>,
    /// Cases accepted although they must be compile errors: why, the case.
    wrongly_accepted: Vec<(&'static str, String)>,
    /// Errors by [`Place`].
    places: [usize; 4],
    /// Time spent on cases that were accepted.
    accepted_time: Duration,
}

impl Stats {
    fn record(&mut self, case: &Case, seed: &'static str, outcome: Outcome, dt: Duration) {
        self.cases += 1;
        self.slowest.push((dt, case.label.clone()));
        self.slowest.sort_by_key(|s| std::cmp::Reverse(s.0));
        self.slowest.truncate(5);
        let k = match self.per_seed.iter().position(|s| s.0 == seed) {
            Some(k) => k,
            None => {
                self.per_seed.push((seed, [0; 5]));
                self.per_seed.len() - 1
            }
        };
        let counts = &mut self.per_seed[k].1;
        counts[0] += 1;
        match outcome {
            Outcome::Accepted => {
                self.accepted += 1;
                self.accepted_time += dt;
                counts[1] += 1;
                if let Some(why) = case.must_fail {
                    self.wrongly_accepted.push((why, case.describe()));
                }
            }
            Outcome::Errors(errors) => {
                self.errors += 1;
                counts[2] += 1;
                for (text, place) in errors {
                    self.places[place as usize] += 1;
                    if matches!(place, Place::CallSite | Place::Elsewhere) {
                        let key: String = text.chars().filter(|c| !c.is_ascii_digit()).collect();
                        let allowed = place == Place::CallSite && syn_end_of_input(&text);
                        let key = format!("{place:?}: {key}");
                        match self.unplaced.iter_mut().find(|u| u.0 == key) {
                            Some(u) => u.1 += 1,
                            None => self.unplaced.push((key, 1, allowed, case.describe())),
                        }
                    }
                }
            }
            Outcome::Malformed(e) => {
                self.malformed.push((e, case.describe()));
                counts[3] += 1;
            }
            Outcome::Panicked(p) => {
                self.panics.push((p, case.clone()));
                counts[4] += 1;
            }
        }
    }
}

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Shrinks a panicking case while the panic keeps its key: whole items, then single tokens and
/// groups' contents, then URDF lines.
fn shrink(case: &Case, key: &str, runner: &mut Runner) -> Case {
    let mut best = case.clone();
    let mut budget = SHRINK_BUDGET;
    let same = |c: &Case, runner: &mut Runner, budget: &mut usize| -> bool {
        if *budget == 0 {
            return false;
        }
        *budget -= 1;
        c.write_urdf();
        matches!(runner.run(&to_stream(&c.tokens)).0, Outcome::Panicked(p) if p.key() == key)
    };
    loop {
        let mut changed = false;
        // Items.
        let mut k = 0;
        while k < items(&best.tokens).len() {
            let (a, b) = items(&best.tokens)[k];
            let mut c = best.clone();
            c.tokens.drain(a..b);
            if same(&c, runner, &mut budget) {
                best = c;
                changed = true;
            } else {
                k += 1;
            }
        }
        // Comma-separated entries of groups (`key: value,`), from the last group.
        let mut paths = Vec::new();
        all_paths(&best.tokens, &mut Vec::new(), &mut paths);
        for p in paths.iter().rev() {
            let Node::Group(_, _, children) = node_at(&best.tokens, p) else {
                continue;
            };
            let is_comma =
                |n: &Node| matches!(n, Node::Tok(TokenTree::Punct(c)) if c.as_char() == ',');
            let commas: Vec<usize> = (0..children.len())
                .filter(|&i| is_comma(&children[i]))
                .collect();
            let mut bounds = vec![0];
            bounds.extend(commas.iter().map(|c| c + 1));
            bounds.push(children.len());
            for w in bounds.windows(2).rev() {
                let (a, b) = (w[0], w[1]);
                if a >= b {
                    continue;
                }
                let mut c = best.clone();
                let i = *p.last().unwrap();
                if let Node::Group(_, _, ch) = &mut holder(&mut c.tokens, p)[i]
                    && b <= ch.len()
                {
                    ch.drain(a..b);
                }
                if same(&c, runner, &mut budget) {
                    best = c;
                    changed = true;
                }
            }
        }
        // Single nodes (from the last, so that earlier paths stay valid).
        let mut paths = Vec::new();
        all_paths(&best.tokens, &mut Vec::new(), &mut paths);
        for p in paths.iter().rev() {
            let mut c = best.clone();
            let i = *p.last().unwrap();
            holder(&mut c.tokens, p).remove(i);
            if same(&c, runner, &mut budget) {
                best = c;
                changed = true;
            }
        }
        // URDF elements spanning lines (`<tag …>` … `</tag>`), then single lines.
        if let Some((path, text)) = best.urdf.clone() {
            let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
            let mut i = lines.len();
            while i > 0 {
                i -= 1;
                let open = lines[i].trim();
                let Some(tag) = open
                    .strip_prefix('<')
                    .filter(|t| !t.starts_with(['/', '?', '!']) && !open.ends_with("/>"))
                    .map(|t| t.split([' ', '>']).next().unwrap_or("").to_string())
                else {
                    continue;
                };
                let close = format!("</{tag}>");
                let Some(j) = (i + 1..lines.len()).find(|&j| lines[j].trim() == close) else {
                    continue;
                };
                let mut shorter = lines.clone();
                shorter.drain(i..=j);
                let mut c = best.clone();
                c.urdf = Some((path.clone(), shorter.join("\n")));
                if same(&c, runner, &mut budget) {
                    lines = shorter;
                    best = c;
                    changed = true;
                    i = i.min(lines.len());
                }
            }
            let mut i = lines.len();
            while i > 0 {
                i -= 1;
                let mut shorter = lines.clone();
                shorter.remove(i);
                let mut c = best.clone();
                c.urdf = Some((path.clone(), shorter.join("\n")));
                if same(&c, runner, &mut budget) {
                    lines = shorter;
                    best = c;
                    changed = true;
                }
            }
        }
        if !changed || budget == 0 {
            break;
        }
    }
    best.write_urdf();
    best
}

/// Runs everything; returns the number of panicking cases, their report, and other failures.
fn fuzz() -> (usize, String, String) {
    let cases_wanted: usize = env_or("COGDYN_FUZZ_CASES", DEFAULT_CASES);
    let seed: u64 = env_or("COGDYN_FUZZ_SEED", DEFAULT_SEED);
    let dir = std::env::temp_dir().join(format!("cogdyn-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let seed_urdf = dir.join("seed.urdf");
    std::fs::write(&seed_urdf, URDF).expect("write seed URDF");
    let span_locations = span_range(Span::call_site()).is_some();

    // (name, definition, URDF text (for `PATH`), weight among the mutated cases). Cheap planar
    // seeds are weighted up, the expensive URDF imports down.
    let seeds: &[(&str, &str, Option<&str>, usize)] = &[
        ("two_link", TWO_LINK, None, 14),
        ("four_bar", FOUR_BAR, None, 10),
        ("parallelogram", PARALLELOGRAM, None, 10),
        ("slider_crank", SLIDER_CRANK, None, 10),
        ("cart_pole", CART_POLE, None, 8),
        ("spatial_arm", SPATIAL_ARM, None, 10),
        ("spatial_loop", SPATIAL_LOOP, None, 8),
        ("spatial_floating", SPATIAL_FLOATING, None, 4),
        ("urdf_floating", URDF_FLOATING, Some(URDF), 2),
        ("urdf_plain", URDF_PLAIN, Some(URDF), 7),
        ("urdf_rich", URDF_RICH, Some(URDF), 6),
        ("urdf_loop", URDF_LOOP, Some(FOUR_BAR_URDF), 5),
    ];

    let mut runner = Runner::default();
    let mut stats = Stats::default();
    let started = Instant::now();
    let _hook = HookGuard::install();

    // The seeds themselves must expand.
    for &(name, src, urdf, _) in seeds {
        let path = dir.join(format!("seed_{name}.urdf"));
        let case = Case {
            label: format!("seed {name}"),
            tokens: definition(src, &path),
            urdf: urdf.map(|u| (path.clone(), u.to_string())),
            must_fail: None,
        };
        case.write_urdf();
        let (outcome, dt) = runner.run(&to_stream(&case.tokens));
        if !matches!(outcome, Outcome::Accepted) {
            let why = match &outcome {
                Outcome::Errors(e) => e
                    .iter()
                    .map(|e| e.0.as_str())
                    .collect::<Vec<_>>()
                    .join("; "),
                Outcome::Malformed(e) => e.clone(),
                Outcome::Panicked(p) => format!("panic {}", p.message),
                Outcome::Accepted => unreachable!(),
            };
            stats.seed_failures.push(format!("{name}: {why}"));
        }
        println!("fuzz: seed {name} expands in {dt:.2?}");
        stats.record(&case, name, outcome, dt);
    }
    let seed_time = started.elapsed();

    // Hand-written cases (`PATH`: the main URDF seed, or the case's own file).
    let verbose = std::env::var_os("COGDYN_FUZZ_VERBOSE").is_some();
    let deep = deep_cases(env_or("COGDYN_FUZZ_DEPTH", 64));
    let hand_written = NASTY
        .iter()
        .map(|&(expect, src)| (expect, src, URDF))
        .chain(NASTY_URDF.iter().copied())
        .chain(deep.iter().map(|src| (Expect::Any, src.as_str(), URDF)));
    for (k, (expect, src, urdf)) in hand_written.enumerate() {
        let path = dir.join(format!("nasty{k:02}.urdf"));
        let case = Case {
            label: format!("hand-written #{k}"),
            tokens: definition(src, &path),
            urdf: src
                .contains("PATH")
                .then(|| (path.clone(), urdf.to_string())),
            must_fail: (expect == Expect::Error).then_some("a bad definition"),
        };
        case.write_urdf();
        let (outcome, dt) = runner.run(&to_stream(&case.tokens));
        if verbose {
            let what = match &outcome {
                Outcome::Accepted => "accepted".to_string(),
                Outcome::Errors(e) => format!("error {}", e[0].0),
                Outcome::Malformed(e) => format!("MALFORMED {e}"),
                Outcome::Panicked(p) => format!("PANIC at {}: {}", p.site, p.message),
            };
            println!("fuzz: hand-written #{k}: {what}");
        }
        stats.record(&case, "hand-written", outcome, dt);
    }
    let nasty_time = started.elapsed() - seed_time;

    // Mutated cases.
    let total_weight: usize = seeds.iter().map(|s| s.3).sum();
    let mut rng = Rng(seed);
    for n in 0..cases_wanted {
        let mut w = rng.below(total_weight);
        let &(name, src, urdf, _) = seeds
            .iter()
            .find(|s| {
                let hit = w < s.3;
                w = w.wrapping_sub(s.3);
                hit
            })
            .unwrap();
        let path = dir.join(format!("case{n:05}.urdf"));
        let mut tokens = definition(src, &path);
        let mut text = urdf.map(str::to_string);
        let mut what = Vec::new();
        let count = match rng.below(100) {
            0..=59 => 1,
            60..=84 => 2,
            _ => 3 + rng.below(3),
        };
        // URDF cases: mostly the file, sometimes the definition, sometimes both.
        let file_share = if text.is_some() { 75 } else { 0 };
        while what.len() < count {
            // An operator without a target ("no …") leaves the case as it was: retry.
            let changed = |d: &str| {
                let d = d.strip_prefix("urdf: ").unwrap_or(d);
                !d.starts_with("no ") && d != "empty"
            };
            let mut d = String::new();
            for _ in 0..20 {
                d = match &mut text {
                    Some(t) if rng.chance(file_share) => {
                        format!("urdf: {}", mutate_urdf(t, &mut rng))
                    }
                    _ => mutate_tokens(&mut tokens, &mut rng),
                };
                if changed(&d) {
                    break;
                }
            }
            what.push(d);
        }
        // One mutation putting a non-finite value in the definition, or a non-finite or negative
        // mass in the file (every number of the seeds is used), must be rejected.
        let must_fail = what.iter().filter(|_| what.len() == 1).find_map(|w| {
            let bad_number = w
                .strip_prefix("number -> ")
                .is_some_and(|x| NON_FINITE.contains(&x));
            let bad_mass = w
                .strip_prefix("urdf: mass = ")
                .is_some_and(|x| ["nan", "inf", "1e999", "-1"].contains(&x));
            (bad_number || bad_mass).then_some("a non-finite value or a negative mass")
        });
        let case = Case {
            label: format!("case {n} ({name}: {})", what.join(", ")),
            tokens,
            urdf: text.map(|t| (path.clone(), t)),
            must_fail,
        };
        case.write_urdf();
        let (outcome, dt) = runner.run(&to_stream(&case.tokens));
        stats.record(&case, name, outcome, dt);
        let _ = std::fs::remove_file(&path);
    }
    let fuzz_time = started.elapsed() - seed_time - nasty_time;

    // Distinct panics, each with a shrunk reproducer (shortest original first).
    let size = |c: &Case| count_nodes(&c.tokens) + c.urdf.as_ref().map_or(0, |u| u.1.len() / 20);
    let mut distinct: Vec<(String, PanicInfo, Case, usize)> = Vec::new();
    for (p, case) in &stats.panics {
        let key = p.key();
        match distinct.iter_mut().find(|d| d.0 == key) {
            Some(d) => {
                d.3 += 1;
                if size(case) < size(&d.2) {
                    d.2 = case.clone();
                }
            }
            None => distinct.push((key, p.clone(), case.clone(), 1)),
        }
    }
    let mut report = String::new();
    for (k, (key, p, case, hits)) in distinct.iter().enumerate() {
        let small = shrink(case, key, &mut runner);
        let _ = write!(
            report,
            "\n#{k}: {hits} case(s): panicked at {}: {}\n    origin: {}\n    reproducer {}\n",
            p.site,
            p.message,
            p.short_origin(),
            small.describe()
        );
    }
    drop(_hook);
    let total = started.elapsed();

    let shrink_time = total - seed_time - nasty_time - fuzz_time;
    let mut summary = format!(
        "fuzz: {} cases ({} mutated, seed {seed:#x}): {} accepted ({} wrongly), {} errors, {} \
         malformed, {} panics ({} distinct)\n\
         fuzz: time {total:.2?}: seeds {seed_time:.2?}, hand-written {nasty_time:.2?}, mutated \
         {fuzz_time:.2?}, shrinking {shrink_time:.2?}; in expand {:.2?}, checking outputs \
         {:.2?} ({} accepted outputs parsed by syn); accepted cases took {:.2?}\n\
         fuzz: spans: {}",
        stats.cases,
        cases_wanted,
        stats.accepted,
        stats.wrongly_accepted.len(),
        stats.errors,
        stats.malformed.len(),
        stats.panics.len(),
        distinct.len(),
        runner.expand_time,
        runner.check_time,
        runner.parsed_accepted,
        stats.accepted_time,
        if span_locations {
            format!(
                "{} errors at an input token, {} at the call site (end of input), {} elsewhere",
                stats.places[Place::Input as usize],
                stats.places[Place::CallSite as usize],
                stats.places[Place::Elsewhere as usize],
            )
        } else {
            "not checked (proc-macro2 without `span-locations`: fallback spans carry no location)"
                .to_string()
        },
    );
    let _ = write!(
        summary,
        "\nfuzz: per seed (cases/accepted/errors/malformed/panics):"
    );
    for (name, c) in &stats.per_seed {
        let _ = write!(
            summary,
            " {name} {}/{}/{}/{}/{};",
            c[0], c[1], c[2], c[3], c[4]
        );
    }
    let _ = write!(summary, "\nfuzz: slowest:");
    for (dt, label) in &stats.slowest {
        let _ = write!(summary, "\n    {dt:.2?} {label}");
    }
    println!("{summary}");
    if !report.is_empty() {
        println!("fuzz: distinct panics:{report}");
    }
    for (key, n, allowed, case) in &stats.unplaced {
        if !allowed {
            println!("fuzz: {n} error(s) not at an input token: {key}\n    {case}");
        }
    }
    for (e, case) in stats.malformed.iter().take(5) {
        println!("fuzz: malformed output: {e}\n    {case}");
    }
    for (why, case) in stats.wrongly_accepted.iter().take(20) {
        println!("fuzz: accepted despite {why}: {case}");
    }
    let _ = std::fs::remove_dir_all(&dir);

    let mut panics = String::new();
    if !distinct.is_empty() {
        let _ = write!(
            panics,
            "{} of {} cases panicked ({} distinct panics); the first ones:{}",
            stats.panics.len(),
            stats.cases,
            distinct.len(),
            report.split("\n#").take(6).collect::<Vec<_>>().join("\n#")
        );
    }
    let mut failures = String::new();
    if !stats.seed_failures.is_empty() {
        let _ = write!(failures, "seeds not accepted: {:?}", stats.seed_failures);
    }
    if !stats.malformed.is_empty() {
        let _ = write!(
            failures,
            "\n{} outputs are neither accepted code nor compile errors; first: {} in {}",
            stats.malformed.len(),
            stats.malformed[0].0,
            stats.malformed[0].1
        );
    }
    if !stats.wrongly_accepted.is_empty() {
        let _ = write!(
            failures,
            "\n{} cases that must be compile errors were accepted; the first ones:",
            stats.wrongly_accepted.len()
        );
        for (why, case) in stats.wrongly_accepted.iter().take(5) {
            let _ = write!(failures, "\n  ({why}) {case}");
        }
    }
    for (key, n, _, case) in stats.unplaced.iter().filter(|u| !u.2).take(3) {
        let _ = write!(
            failures,
            "\n{n} error(s) do not point at a token of the input: {key}\n    {case}"
        );
    }
    (stats.panics.len(), panics, failures)
}

/// syn's error at the end of the top-level input, which it reports at the call site (in rustc:
/// the macro invocation).
fn syn_end_of_input(message: &str) -> bool {
    let m = message.trim_start_matches('"');
    m.starts_with("unexpected end of input") || m.starts_with("expected ")
}

#[test]
fn bad_input_never_panics() {
    let (panics, report, failures) = std::thread::Builder::new()
        .name("fuzz".into())
        .stack_size(STACK)
        .spawn(fuzz)
        .expect("spawn fuzz thread")
        .join()
        .expect("the fuzz harness itself panicked");
    assert!(failures.is_empty(), "\n{failures}\n{report}");
    assert_eq!(panics, 0, "\n{report}");
}
