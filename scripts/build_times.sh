#!/usr/bin/env bash
# Release build time of one generated mechanism, per model of docs/performance.md's scaling table:
# a throwaway crate holding only that model (`cog_mechanism! { urdf: …; }`) is built with
# `cargo build --release` against this workspace's cogdyn (dependencies built once first, so the
# time is the macro expansion plus rustc on the generated code). Not run by CI.
#
#   scripts/build_times.sh [MODEL.urdf ...]     # default: models/chain{2,4,8,16,32}.urdf models/tree31.urdf models/panda.urdf
#                                                 (talos*, solo* URDFs are built on a floating base)
#   KERNELS=all scripts/build_times.sh ...       # the probe calls every dynamics kernel, derivatives included
#   ATTR='#[cogdyn(derivatives = false)]' scripts/build_times.sh ...   # an attribute on the probe
#
# Prints `model seconds` rows. By default the probe calls `inverse_dynamics` and `mass_matrix` only:
# generic kernels nobody calls are expanded and type-checked but never compiled to machine code.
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
  nq="{ Probe::<f64>::DOF }"
  coriolis='m.coriolis_matrix(&q, &v)[0]'
  case $model in *panda*) extra='root: "panda_link0"; lock: { panda_finger_joint1: 0.0, panda_finger_joint2: 0.0 };' ;; esac
  # Floating bases (q has NQ = NV + 1 entries; no Coriolis matrix).
  case $model in
    *talos*) extra='base: floating; lock: { gripper_left_joint: 0.0, gripper_right_joint: 0.0 };' ;;
    *solo*) extra='base: floating;' ;;
  esac
  case $model in *talos* | *solo*) nq="{ Probe::<f64>::NQ }"; coriolis='0.0' ;; esac
  cat >"$WORK/src/main.rs" <<RS
cogdyn::cog_mechanism! {
    ${ATTR:-}
    pub struct Probe;
    urdf: "$ROOT/$model";
    $extra
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
}
fn main() {
    let m = Probe::new();
    let q = std::hint::black_box(cogdyn::nalgebra::SVector::<f64, $nq>::zeros());
    let v = std::hint::black_box(cogdyn::nalgebra::SVector::<f64, { Probe::<f64>::DOF }>::zeros());
    println!("{}", m.inverse_dynamics(&q, &v, &v)[0] + m.mass_matrix(&q)[0]);
    $(if [ "${KERNELS:-}" = all ]; then echo '
    let (a, b) = m.inverse_dynamics_derivatives(&q, &v, &v);
    let (c, d, e) = m.forward_dynamics_derivatives(&q, &v, &v).unwrap();
    println!("{} {} {} {} {}", a[0] + b[0], c[0] + d[0] + e[0], '"$coriolis"', m.regressor(&q, &v, &v)[0], m.gravity_torques_derivative(&q)[0]);
    println!("{} {} {}", m.forward_dynamics(&q, &v, &v).unwrap()[0], m.bias(&q, &v)[0], m.kinetic_energy(&q, &v) + m.potential_energy(&q));'; fi)
}
RS
  start=$(date +%s.%N)
  (cd "$WORK" && CARGO_TARGET_DIR="$ROOT/target/build-times-target" cargo build --release --quiet)
  end=$(date +%s.%N)
  printf '%s %.1f\n' "$(basename "$model" .urdf)" "$(echo "$end - $start" | bc)"
done
