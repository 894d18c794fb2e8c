#!/usr/bin/env bash
# Release build time of one generated mechanism, per model of docs/performance.md's scaling table:
# a throwaway crate holding only that model (`cog_mechanism! { urdf: …; }`) is built with
# `cargo build --release` against this workspace's cogdyn (dependencies built once first, so the
# time is the macro expansion plus rustc on the generated code). Not run by CI.
#
#   scripts/build_times.sh [MODEL.urdf ...]     # default: models/chain{2,4,8,16,32}.urdf models/tree31.urdf models/panda.urdf
#
# Prints `model seconds` rows.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
WORK=${WORK:-target/build-times}
MODELS=("$@")
[ ${#MODELS[@]} -gt 0 ] || MODELS=(models/chain2.urdf models/chain4.urdf models/chain8.urdf models/chain16.urdf models/chain32.urdf models/tree31.urdf models/panda.urdf)
mkdir -p "$WORK/src"
cat >"$WORK/Cargo.toml" <<TOML
[package]
name = "build-time-probe"
version = "0.0.0"
edition = "2024"
publish = false

[dependencies]
cogdyn = { path = "$ROOT" }

[workspace]
TOML
echo 'fn main() {}' >"$WORK/src/main.rs"
(cd "$WORK" && CARGO_TARGET_DIR="$ROOT/target/build-times-target" cargo build --release --quiet)
for model in "${MODELS[@]}"; do
  extra=""
  case $model in *panda*) extra='root: "panda_link0"; lock: { panda_finger_joint1: 0.0, panda_finger_joint2: 0.0 };' ;; esac
  cat >"$WORK/src/main.rs" <<RS
cogdyn::cog_mechanism! {
    pub struct Probe;
    urdf: "$ROOT/$model";
    $extra
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
}
fn main() {
    let m = Probe::new();
    let q = cogdyn::nalgebra::SVector::<f64, { Probe::<f64>::DOF }>::zeros();
    println!("{}", m.inverse_dynamics(&q, &q, &q)[0] + m.mass_matrix(&q)[0]);
}
RS
  start=$(date +%s.%N)
  (cd "$WORK" && CARGO_TARGET_DIR="$ROOT/target/build-times-target" cargo build --release --quiet)
  end=$(date +%s.%N)
  printf '%s %.1f\n' "$(basename "$model" .urdf)" "$(echo "$end - $start" | bc)"
done
