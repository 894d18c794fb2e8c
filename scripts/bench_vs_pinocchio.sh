#!/usr/bin/env bash
# cogdyn side by side with Pinocchio: same models, same states, same -O level and CPU flags,
# one table. See docs/performance.md. Not run by CI.
#
#   scripts/bench_vs_pinocchio.sh            # fresh machine: venv + Pinocchio build take ~5 min
#
# Environment knobs: ROUNDS (interleaved rounds, default 10), SAMPLES (samples per function per
# round and side, default 10), OPT (-O level of both sides, default 3), PIN_VENV (default
# target/pin-venv), PYTHON (to create the venv, default python3); CARGO_TARGET_DIR is honoured
# when looking for the Rust binary.
#
# Output: the table on stdout, target/peer-bench/pinocchio.csv
# (model,function,cogdyn_ns,pinocchio_ns,ratio: medians in ns, ratio = pinocchio_ns / cogdyn_ns),
# the raw samples in target/peer-bench/samples-{cogdyn,pinocchio}.csv.
set -euo pipefail

cd "$(dirname "$0")/.."
ROUNDS=${ROUNDS:-10}
SAMPLES=${SAMPLES:-10}
OPT=${OPT:-3}
VENV=${PIN_VENV:-target/pin-venv}
OUT=target/peer-bench

# ---------------------------------------------------------------------------------------------
# The models: cogdyn name (a model of benches/bench_timing.rs) and the Pinocchio model spec
# (a planar model built in code in scripts/pinocchio_bench.cpp, or NAME=urdf:PATH[:LOCKED,...]
# with the listed joints locked at their neutral position by buildReducedModel, or
# NAME=urdf-floating:PATH[:LOCKED,...], the same on a free-flyer root joint).
#
# panda: the 7-DOF Franka Panda from models/panda.urdf, the file cogdyn's `urdf:` reads
# (byte-for-byte example-robot-data's, which the `pin` wheel also ships), fingers locked at 0.
# chain8/16/32, tree31: the synthetic scaling models (scripts/make_tree_urdf.py writes the files;
# benches/common/synthetic.rs reads the same ones). Every open chain but chain32 (built with
# #[cogdyn(derivatives = false)]) also gets the derivative rows.
# solo12, panda_floating: floating bases (cogdyn `base: floating;`, Pinocchio
# buildModel(path, JointModelFreeFlyer(), model); NQ = NV + 1, random unit quaternions):
# Solo-12 from models/solo12.urdf (NQ 19, NV 18) and the Panda above on a free-flyer (NQ 14,
# NV 13). benches/common/floating.rs; no derivative rows.
# A URDF row switches the C++ build to the URDF-enabled variant (PINOCCHIO_BENCH_URDF).
MODELS=(
  "two_link two_link"
  "four_bar four_bar"
  "five_bar five_bar"
  "panda    panda=urdf:models/panda.urdf:panda_finger_joint1,panda_finger_joint2"
  "chain8   chain8=urdf:models/chain8.urdf"
  "chain16  chain16=urdf:models/chain16.urdf"
  "chain32  chain32=urdf:models/chain32.urdf"
  "tree31   tree31=urdf:models/tree31.urdf"
  "solo12   solo12=urdf-floating:models/solo12.urdf"
  "panda_floating panda_floating=urdf-floating:models/panda.urdf:panda_finger_joint1,panda_finger_joint2"
)
# ---------------------------------------------------------------------------------------------

say() { printf '== %s\n' "$*" >&2; }

for tool in "${CXX:-g++}" "${PYTHON:-python3}" cargo; do
  if ! command -v "$tool" >/dev/null; then
    say "error: $tool not found (needs a C++17 compiler, Python 3 with venv, and cargo)"
    exit 1
  fi
done

# 1. Pinocchio from PyPI into its own venv: the wheel ships the C++ headers and libraries under
#    its cmeel prefix; Eigen and the urdfdom headers come as separate cmeel wheels.
if [ ! -x "$VENV/bin/python" ]; then
  say "creating $VENV"
  "${PYTHON:-python3}" -m venv "$VENV"
fi
if ! "$VENV/bin/python" -c 'import pinocchio, sys; sys.exit(0 if pinocchio.__version__.startswith("4.") else 1)' 2>/dev/null \
   || [ ! -d "$("$VENV/bin/python" -m cmeel cmake 2>/dev/null)/include/eigen3" ]; then
  say "installing pin 4.x, cmeel-eigen, cmeel-urdfdom-headers into $VENV"
  "$VENV/bin/python" -m pip install --quiet --upgrade pip
  "$VENV/bin/python" -m pip install --quiet 'pin>=4,<5' cmeel-eigen 'cmeel-urdfdom-headers==3.0.0'
fi
PREFIX=$("$VENV/bin/python" -m cmeel cmake 2>/dev/null)
PIN_VERSION=$("$VENV/bin/python" -c 'import pinocchio; print(pinocchio.__version__)')

NAMES=()
SPECS=()
URDF=0
for row in "${MODELS[@]}"; do
  read -r name spec <<<"$row"
  spec=${spec//@PREFIX@/$PREFIX}
  NAMES+=("$name")
  SPECS+=("$spec")
  case $spec in *=urdf:* | *=urdf-floating:*) URDF=1 ;; esac
done

mkdir -p "$OUT"

# 2. The C++ benchmark, header-only so that OPT and the (generic) CPU flags reach Pinocchio's
#    algorithms; no -march/-mtune: x86-64 baseline, as rustc's default target CPU.
CXXFLAGS=(-std=c++17 "-O$OPT" -DNDEBUG -Wno-deprecated-declarations
  -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30
  -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12
  -I"$PREFIX/include" -I"$PREFIX/include/eigen3")
LDFLAGS=()
if [ "$URDF" = 1 ]; then
  CXXFLAGS+=(-I"$PREFIX/include/urdfdom_headers" -I"$PREFIX/include/urdfdom"
    -DPINOCCHIO_BENCH_URDF -DPINOCCHIO_WITH_URDFDOM
    -DPINOCCHIO_URDFDOM_HEADERS_MAJOR_VERSION=3 -DPINOCCHIO_URDFDOM_HEADERS_MINOR_VERSION=0
    -DPINOCCHIO_URDFDOM_HEADERS_PATCH_VERSION=0)
  LDFLAGS+=(-L"$PREFIX/lib" -Wl,-rpath,"$PREFIX/lib" -lpinocchio_parsers -lpinocchio_default
    -lurdfdom_model -lboost_filesystem -lboost_serialization)
fi
CXX=${CXX:-g++}
BIN=$OUT/pinocchio_bench
[ "$URDF" = 0 ] || BIN=$BIN-urdf
STAMP=$(
  {
    cat scripts/pinocchio_bench.cpp
    echo "$CXX ${CXXFLAGS[*]} ${LDFLAGS[*]} $PIN_VERSION"
  } | sha256sum | cut -c1-16
)
if [ ! -x "$BIN" ] || [ "$(cat "$BIN.stamp" 2>/dev/null)" != "$STAMP" ]; then
  say "building $BIN against Pinocchio $PIN_VERSION (header-only, -O$OPT; takes minutes and 3-5 GB of memory)"
  "$CXX" "${CXXFLAGS[@]}" scripts/pinocchio_bench.cpp -o "$BIN" "${LDFLAGS[@]}"
  echo "$STAMP" >"$BIN.stamp"
fi

# 3. The Rust side: release, opt-level OPT, no target-cpu (RUSTFLAGS from the environment are
#    dropped so that both sides see the same flags).
if grep -rqs 'target-cpu' .cargo/config.toml .cargo/config ~/.cargo/config.toml 2>/dev/null; then
  say "warning: a cargo config sets target-cpu; the two sides may not use the same CPU flags"
fi
say "building benches/bench_timing.rs (release, opt-level $OPT)"
env -u RUSTFLAGS -u CARGO_ENCODED_RUSTFLAGS CARGO_PROFILE_RELEASE_OPT_LEVEL="$OPT" \
  cargo build --quiet --release -p cogdyn-benches --bin bench_timing
RUST=${CARGO_TARGET_DIR:-target}/release/bench_timing

# 4. The same states for both sides, and the check: Pinocchio must return the same torques,
#    mass matrices, biases and accelerations as cogdyn for every state before any timing, and
#    for the open chains with derivative methods the same derivatives (computeRNEADerivatives,
#    computeABADerivatives) and Coriolis matrices (computeCoriolisMatrix), to 1e-9 relative.
#    Floating bases: the same four checks, q with its quaternion, v and a in the base frame.
rm -rf "$OUT/states"
"$RUST" states "$OUT/states" >&2
say "checking that both sides agree on every benchmark state"
"$BIN" check "$OUT/states" "${SPECS[@]}" >&2

# 5. Timing, interleaved: rounds alternate which side goes first, so that drift over the run
#    (clock, other load) falls on both. Both processes pinned to the same CPU when possible.
PIN_CPU=()
if command -v taskset >/dev/null && [ "$(nproc)" -gt 1 ]; then
  PIN_CPU=(taskset -c "$(($(nproc) - 1))")
fi
RS=$OUT/samples-cogdyn.csv
PS=$OUT/samples-pinocchio.csv
: >"$RS"
: >"$PS"
for ((r = 1; r <= ROUNDS; r++)); do
  say "round $r/$ROUNDS"
  if ((r % 2)); then
    "${PIN_CPU[@]}" "$RUST" time "$SAMPLES" "$RS" "${NAMES[@]}"
    "${PIN_CPU[@]}" "$BIN" time "$OUT/states" "$SAMPLES" "$PS" "${SPECS[@]}"
  else
    "${PIN_CPU[@]}" "$BIN" time "$OUT/states" "$SAMPLES" "$PS" "${SPECS[@]}"
    "${PIN_CPU[@]}" "$RUST" time "$SAMPLES" "$RS" "${NAMES[@]}"
  fi
done

# 6. The table and the CSV.
"$VENV/bin/python" - "$RS" "$PS" "$OUT/pinocchio.csv" "$PIN_VERSION" "$OPT" "${NAMES[@]}" <<'EOF'
import statistics, sys
from collections import defaultdict

rs, ps, out, version, opt, *models = sys.argv[1:]

def load(path):
    d, algo = defaultdict(list), {}
    for line in open(path):
        model, function, algorithm, ns = line.strip().split(",")
        d[(model, function)].append(float(ns))
        algo[(model, function)] = algorithm
    return d, algo

cog, _ = load(rs)
pin, algo = load(ps)
order = ["inverse_dynamics", "mass_matrix", "bias", "forward_dynamics",
         "inverse_dynamics_derivatives", "forward_dynamics_derivatives", "coriolis_matrix",
         "tree_inverse_dynamics", "tree_mass_matrix", "tree_bias", "tree_forward_dynamics",
         "solve_warm", "solve_cold"]
keys = sorted(cog, key=lambda k: (models.index(k[0]) if k[0] in models else 99,
                                  order.index(k[1]) if k[1] in order else 99, k[1]))

w = max([9] + [len(m) for m in models])

def mmm(v):
    return f"{min(v):9.1f} {statistics.median(v):9.1f} {max(v):9.1f}"

print(f"cogdyn vs Pinocchio {version}: ns per call, min / median / max over all samples "
      f"(-O{opt}, generic x86-64 flags on both sides); ratio = Pinocchio median / cogdyn median")
print()
head = (f"{'model':{w}} {'function':28} {'cogdyn':>9} {'':9} {'':9}   {'Pinocchio':22} {'':>9} {'':9} {'':9}  {'ratio':>6}\n"
        f"{'':{w}} {'':28} {'min':>9} {'median':>9} {'max':>9}   {'algorithm':22} {'min':>9} {'median':>9} {'max':>9}  {'':>6}")
print(head)
print("-" * len(head.splitlines()[1]))
rows = []
for k in keys:
    c = cog[k]
    cm = statistics.median(c)
    if k in pin:
        p = pin[k]
        pm = statistics.median(p)
        ratio = pm / cm
        print(f"{k[0]:{w}} {k[1]:28} {mmm(c)}   {algo[k]:22} {mmm(p)}  {ratio:5.2f}x")
        rows.append(f"{k[0]},{k[1]},{cm:.1f},{pm:.1f},{ratio:.3f}")
    else:
        print(f"{k[0]:{w}} {k[1]:28} {mmm(c)}   (none)")
        rows.append(f"{k[0]},{k[1]},{cm:.1f},,")
with open(out, "w") as f:
    f.write("model,function,cogdyn_ns,pinocchio_ns,ratio\n")
    f.write("\n".join(rows) + "\n")
print()
print("closed loops: tree_* = the cut tree (cogdyn tree_* kernels vs Pinocchio on the same tree);")
print("forward_dynamics = closed-loop forward dynamics (cogdyn forward_dynamics_at vs constraintDynamics);")
print("(none) = Pinocchio has no counterpart (closed-loop inverse dynamics, H and bias in the")
print("independent coordinates, loop-closure position solve).")
print("open chains: inverse_dynamics_derivatives = (dtau/dq, dtau/dqd) vs computeRNEADerivatives,")
print("which also fills M = dtau/dqdd; forward_dynamics_derivatives = (dqdd/dq, dqdd/dqd, H^-1) vs")
print("computeABADerivatives (the same three); coriolis_matrix = C(q, qd) vs computeCoriolisMatrix.")
print("floating bases (solo12, panda_floating): q = [p, unit quaternion, joints], v and a in the")
print("base frame (Pinocchio's free-flyer); the same four functions.")
print(f"written: {out}")
EOF
