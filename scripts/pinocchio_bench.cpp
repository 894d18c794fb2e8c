// Pinocchio side of scripts/bench_vs_pinocchio.sh.
//
// Builds the benchmark models in code (planar mechanisms: revolute-Z joints; closed loops as the
// same cut tree plus one CONTACT_3D point constraint per loop joint), reads the states and the
// reference results written by `cargo run --release -p cogdyn-benches --bin bench_timing -- states DIR`,
// checks that Pinocchio returns the same torques, mass matrices, biases and accelerations (and,
// for open chains with derivatives, the same derivatives and Coriolis matrices), and times each
// algorithm with the loop structure of benches/bench_timing.rs.
//
//   pinocchio_bench check DIR MODEL...                 exit 1 on any mismatch
//   pinocchio_bench time DIR SAMPLES OUT.csv MODEL...  appends `model,function,algorithm,ns`
//   pinocchio_bench describe MODEL...                   joints, placements and inertias
//
// MODEL is a planar model built below (two_link, four_bar, five_bar) or, when compiled with
// -DPINOCCHIO_BENCH_URDF, `NAME=urdf:PATH[:LOCKED_JOINT,...]` (fixed base; the locked joints are
// fixed at their neutral position with buildReducedModel) or `NAME=urdf-floating:PATH[:LOCKED...]`
// (the same on a free-flyer root joint, pin::JointModelFreeFlyer: nq = nv + 1).
//
// Compiled header-only (no PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION) so that the script's -O level
// and CPU flags reach Pinocchio's algorithms, exactly as rustc's reach the generated Rust code.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "pinocchio/multibody.hpp"
#include "pinocchio/algorithm/rnea.hpp"
#include "pinocchio/algorithm/crba.hpp"
#include "pinocchio/algorithm/aba.hpp"
#include "pinocchio/algorithm/rnea-derivatives.hpp"
#include "pinocchio/algorithm/aba-derivatives.hpp"
#include "pinocchio/algorithm/constrained-dynamics.hpp"
#ifdef PINOCCHIO_BENCH_URDF
#include "pinocchio/algorithm/joint-configuration.hpp"
#include "pinocchio/algorithm/model.hpp"
#include "pinocchio/parsers/urdf.hpp"
#endif

namespace pin = pinocchio;
using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using Constraint = pin::RigidConstraintModel;
using ConstraintData = pin::RigidConstraintData;
using ConstraintVec = PINOCCHIO_STD_VECTOR_WITH_EIGEN_ALLOCATOR(Constraint);
using ConstraintDataVec = PINOCCHIO_STD_VECTOR_WITH_EIGEN_ALLOCATOR(ConstraintData);

// ---------------------------------------------------------------------------------------------
// Models. Numbers as in benches/common/mod.rs; gravity is set from the states file. URDF models
// (the Panda: models/panda.urdf, the file cogdyn's `urdf:` reads) are loaded with
// pin::urdf::buildModel (fixed base, root = the file's root link, or with a JointModelFreeFlyer
// root joint for `urdf-floating:`) and reduced.

struct Bench {
  pin::Model model;
  ConstraintVec loops;  // empty for a tree
};

static pin::SE3 at(double x, double y) {
  return pin::SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(x, y, 0.0));
}

// A planar link: mass, rotational inertia about the COG (the z entry; x and y get the same
// value, which planar motion never excites), COG in the link frame.
static pin::Inertia planar_link(double m, double izz, double cx, double cy) {
  return pin::Inertia(m, Eigen::Vector3d(cx, cy, 0.0),
                      Eigen::Vector3d(izz, izz, izz).asDiagonal().toDenseMatrix());
}

static pin::JointIndex revolute(pin::Model & model, pin::JointIndex parent, double x, double y,
                                const std::string & name, const pin::Inertia & body) {
  pin::JointIndex j = model.addJoint(parent, pin::JointModelRZ(), at(x, y), name);
  model.appendBodyToJoint(j, body, pin::SE3::Identity());
  return j;
}

// A loop joint: a point of `a` (in its frame) coincides with a point of `b`.
static Constraint point_loop(const pin::Model & model, pin::JointIndex a, double ax, double ay,
                             pin::JointIndex b, double bx, double by) {
  return Constraint(pin::CONTACT_3D, model, a, at(ax, ay), b, at(bx, by), pin::LOCAL);
}

static Bench two_link() {
  Bench b;
  const pin::Inertia link = planar_link(1.54e-2, 1.29e-5, 0.05, 0.0);
  pin::JointIndex j1 = revolute(b.model, 0, 0.0, 0.0, "th1", link);
  revolute(b.model, j1, 0.10, 0.0, "th2", link);
  return b;
}

static Bench four_bar() {
  Bench b;
  const pin::Inertia bar = planar_link(0.628, 2.11e-3, 0.10, 0.0);
  pin::JointIndex a = revolute(b.model, 0, 0.0, 0.0, "A", bar);
  pin::JointIndex bj = revolute(b.model, a, 0.20, 0.0, "B", bar);
  pin::JointIndex d = revolute(b.model, 0, 0.20, 0.0, "D", bar);
  b.loops.push_back(point_loop(b.model, bj, 0.20, 0.0, d, 0.20, 0.0));
  return b;
}

static Bench five_bar() {
  Bench b;
  const double m = 0.2, lp = 0.15, ld = 0.20;
  const pin::Inertia prox = planar_link(m, m * lp * lp / 12.0, lp / 2.0, 0.0);
  const pin::Inertia dist = planar_link(m, m * ld * ld / 12.0, ld / 2.0, 0.0);
  pin::JointIndex l1 = revolute(b.model, 0, 0.0, 0.0, "left", prox);
  pin::JointIndex l2 = revolute(b.model, l1, lp, 0.0, "lelbow", dist);
  pin::JointIndex r1 = revolute(b.model, 0, 0.10, 0.0, "right", prox);
  pin::JointIndex r2 = revolute(b.model, r1, lp, 0.0, "relbow", dist);
  b.loops.push_back(point_loop(b.model, l2, ld, 0.0, r2, ld, 0.0));
  return b;
}

static Bench build(const std::string & spec, std::string & name) {
  std::string::size_type eq = spec.find('=');
  name = spec.substr(0, eq);
  if (eq == std::string::npos) {
    if (name == "two_link") return two_link();
    if (name == "four_bar") return four_bar();
    if (name == "five_bar") return five_bar();
    throw std::runtime_error("unknown planar model `" + name + "`");
  }
  std::string rest = spec.substr(eq + 1);
  const bool floating = rest.rfind("urdf-floating:", 0) == 0;
  if (!floating && rest.rfind("urdf:", 0) != 0)
    throw std::runtime_error("bad model spec `" + spec + "`");
#ifdef PINOCCHIO_BENCH_URDF
  rest = rest.substr(floating ? 14 : 5);
  std::string path = rest, locked;
  std::string::size_type colon = rest.find(':');
  if (colon != std::string::npos) {
    path = rest.substr(0, colon);
    locked = rest.substr(colon + 1);
  }
  pin::Model full;
  if (floating)
    pin::urdf::buildModel(path, pin::JointModelFreeFlyer(), full);
  else
    pin::urdf::buildModel(path, full);
  std::vector<pin::JointIndex> lock;
  std::stringstream ss(locked);
  for (std::string j; std::getline(ss, j, ',');) {
    if (j.empty()) continue;
    if (!full.existJointName(j)) throw std::runtime_error("no joint `" + j + "` in " + path);
    lock.push_back(full.getJointId(j));
  }
  Bench b;
  b.model = lock.empty() ? full : pin::buildReducedModel(full, lock, pin::neutral(full));
  return b;
#else
  throw std::runtime_error("`" + spec + "`: rebuild with -DPINOCCHIO_BENCH_URDF");
#endif
}

// ---------------------------------------------------------------------------------------------
// States: DIR/MODEL.csv, written by benches/bench_timing.rs.
//
//   # nv=N nact=A closed=0|1 derivatives=0|1 gravity=gx,gy,gz actuated=i,j,...[ joints=NAME,...]
//     [ nq=NQ base=floating]
//   header
//   q[NQ], qd[N], qdd[N], tau[N], H[N*N] (row-major), bias[N], tau_act[A]   one state per row
//
// NQ = N unless the line says otherwise. `base=floating` (NQ = N + 1): q = [x, y, z, qx, qy, qz,
// qw, joints...] and qd, qdd, tau = [linear, angular (base frame), joints...], the conventions
// of Pinocchio's free-flyer; the model's first joint must be a JointModelFreeFlyer and `joints`
// names the joints after it.
//
// For a closed loop, q is closed, qd = E qda and qdd = E qdda + γ; tau, H and bias are the cut
// tree's (cogdyn `tree_*`); tau_act are the actuator torques that produce that motion.
// `joints` (open chains): cogdyn's coordinate names in order; Pinocchio's joints must have the
// same names in the same order (one coordinate each), or the run stops. `derivatives=1` (open
// chains whose cogdyn type has derivative methods): DIR/MODEL.derivatives.csv comes with it.

struct State {
  Vec q, qd, qdd, tau, bias, tau_tree_applied;  // tau_tree_applied = Sᵀ tau_act (zeros elsewhere)
  Mat h;
};

// cogdyn's derivatives at a state (derivatives=1), DIR/MODEL.derivatives.csv, one row per state of
// DIR/MODEL.csv in the same order, each N x N row-major, entry (i, k) = d out_i / d in_k:
//
//   # nv=N states=K
//   header
//   dtau_dq, dtau_dqd (inverse_dynamics_derivatives at q, qd, qdd),
//   dqdd_dq, dqdd_dqd, minv (forward_dynamics_derivatives at q, qd, tau), coriolis (q, qd)
struct Derivs {
  Mat dtau_dq, dtau_dqd, dqdd_dq, dqdd_dqd, minv, coriolis;
};

struct States {
  int nq = 0, nv = 0, nact = 0;
  bool closed = false;
  bool floating = false;
  bool derivatives = false;
  Eigen::Vector3d gravity = Eigen::Vector3d::Zero();
  std::vector<int> actuated;
  std::vector<std::string> joints;  // empty: not checked
  std::vector<State> rows;
};

static std::string meta(const std::string & line, const std::string & key, bool required = true) {
  std::string::size_type p = line.find(" " + key + "=");
  if (p == std::string::npos) {
    if (!required) return "";
    throw std::runtime_error("states: no `" + key + "` in the first line");
  }
  ++p;
  p += key.size() + 1;
  return line.substr(p, line.find(' ', p) - p);
}

static States read_states(const std::string & dir, const std::string & name) {
  std::ifstream in(dir + "/" + name + ".csv");
  if (!in) throw std::runtime_error("cannot read " + dir + "/" + name + ".csv");
  States s;
  std::string line;
  std::getline(in, line);
  s.nv = std::stoi(meta(line, "nv"));
  const std::string nq = meta(line, "nq", false);
  s.nq = nq.empty() ? s.nv : std::stoi(nq);
  s.floating = meta(line, "base", false) == "floating";
  if (s.floating != (s.nq != s.nv))
    throw std::runtime_error("states: nq != nv without base=floating (or the reverse) in " + name);
  s.nact = std::stoi(meta(line, "nact"));
  s.closed = meta(line, "closed") == "1";
  s.derivatives = meta(line, "derivatives") == "1";
  std::stringstream g(meta(line, "gravity"));
  int gk = 0;
  for (std::string x; std::getline(g, x, ',');) {
    if (gk == 3) throw std::runtime_error("states: gravity needs 3 components in " + name);
    s.gravity[gk++] = std::stod(x);
  }
  if (gk != 3) throw std::runtime_error("states: gravity needs 3 components in " + name);
  std::stringstream act(meta(line, "actuated"));
  for (std::string i; std::getline(act, i, ',');) s.actuated.push_back(std::stoi(i));
  std::stringstream jn(meta(line, "joints", false));
  for (std::string j; std::getline(jn, j, ',');) s.joints.push_back(j);
  std::getline(in, line);  // header
  const int n = s.nv;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::vector<double> v;
    std::stringstream ls(line);
    for (std::string f; std::getline(ls, f, ',');) v.push_back(std::strtod(f.c_str(), nullptr));
    if (int(v.size()) != s.nq + 4 * n + n * n + s.nact)
      throw std::runtime_error("states: wrong number of columns in " + name);
    State st;
    int k = 0;
    auto take = [&](int len) {
      Vec x = Eigen::Map<Vec>(v.data() + k, len);
      k += len;
      return x;
    };
    st.q = take(s.nq);
    st.qd = take(n);
    st.qdd = take(n);
    st.tau = take(n);
    Vec h = take(n * n);
    st.h = Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      h.data(), n, n);
    st.bias = take(n);
    Vec tau_act = take(s.nact);
    st.tau_tree_applied = Vec::Zero(n);
    for (int a = 0; a < s.nact; ++a) st.tau_tree_applied[s.actuated[a]] = tau_act[a];
    s.rows.push_back(st);
  }
  if (s.rows.empty()) throw std::runtime_error("states: no rows in " + name);
  return s;
}

static std::vector<Derivs> read_derivatives(const std::string & dir, const std::string & name,
                                            int n) {
  const std::string path = dir + "/" + name + ".derivatives.csv";
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path);
  std::string line;
  std::getline(in, line);
  if (std::stoi(meta(line, "nv")) != n) throw std::runtime_error("derivatives: wrong nv in " + path);
  std::getline(in, line);  // header
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  std::vector<Derivs> rows;
  std::vector<double> v;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    v.clear();
    for (const char * p = line.c_str(); *p;) {
      char * end;
      v.push_back(std::strtod(p, &end));
      if (end == p) throw std::runtime_error("derivatives: bad number in " + path);
      p = *end == ',' ? end + 1 : end;
    }
    if (int(v.size()) != 6 * n * n)
      throw std::runtime_error("derivatives: wrong number of columns in " + path);
    auto take = [&](int k) -> Mat { return Eigen::Map<RowMajor>(v.data() + k * n * n, n, n); };
    rows.push_back(Derivs{take(0), take(1), take(2), take(3), take(4), take(5)});
  }
  return rows;
}

// ---------------------------------------------------------------------------------------------

struct Runner {
  std::string name;
  Bench bench;
  States states;
  pin::Data data;
  ConstraintDataVec loop_datas;
  pin::ProximalSettings prox;

  Runner(const std::string & spec, const std::string & dir) {
    bench = build(spec, name);
    states = read_states(dir, name);
    if (bench.model.nv != states.nv)
      throw std::runtime_error(name + ": Pinocchio model has nv = " + std::to_string(bench.model.nv) +
                               ", the states " + std::to_string(states.nv));
    if (bench.model.nq != states.nq)
      throw std::runtime_error(name + ": Pinocchio model has nq = " + std::to_string(bench.model.nq) +
                               ", the states " + std::to_string(states.nq));
    // A floating base: joint 1 is the free-flyer (q[0..7], v[0..6]); every other joint is
    // revolute or prismatic (one coordinate each).
    const int first = states.floating ? 2 : 1;  // first one-coordinate joint
    const int dq = states.floating ? 7 : 0, dv = states.floating ? 6 : 0;
    if (states.floating &&
        (bench.model.njoints < 2 || bench.model.joints[1].shortname() != "JointModelFreeFlyer" ||
         bench.model.joints[1].idx_q() != 0 || bench.model.joints[1].idx_v() != 0))
      throw std::runtime_error(name + ": base=floating, but Pinocchio's first joint is not a free-flyer");
    for (int j = first; j < bench.model.njoints; ++j)
      if (bench.model.joints[j].nq() != 1 || bench.model.joints[j].nv() != 1)
        throw std::runtime_error(name + ": joint " + bench.model.names[j] +
                                 " is not a one-coordinate joint (only revolute/prismatic joints"
                                 " after the free-flyer are benchmarked)");
    if (!states.joints.empty()) {
      bool same = int(states.joints.size()) == bench.model.njoints - first;
      for (int j = first; same && j < bench.model.njoints; ++j)
        same = bench.model.names[j] == states.joints[j - first] &&
               bench.model.joints[j].idx_q() == dq + j - first &&
               bench.model.joints[j].idx_v() == dv + j - first;
      if (!same) {
        std::string got;
        for (int j = first; j < bench.model.njoints; ++j) got += " " + bench.model.names[j];
        throw std::runtime_error(name + ": Pinocchio's joints (" + got +
                                 " ) are not cogdyn's coordinates in cogdyn's order");
      }
    }
    bench.model.gravity = pin::Motion(states.gravity, Eigen::Vector3d::Zero());
    data = pin::Data(bench.model);
    for (const Constraint & c : bench.loops) loop_datas.push_back(ConstraintData(c));
    // Planar loops: the z row of each point constraint is identically zero, so the KKT system
    // needs the proximal damping Pinocchio documents for redundant constraints (mu = 1e-12);
    // one iteration (a single factorisation).
    prox = pin::ProximalSettings(1e-12, 1e-12, 1);
    if (!bench.loops.empty()) pin::initConstraintDynamics(bench.model, data, bench.loops, loop_datas);
  }

  const Vec & constrained(const State & s) {
    return pin::constraintDynamics(bench.model, data, s.q, s.qd, s.tau_tree_applied, bench.loops,
                                   loop_datas, prox);
  }
};

static double rel_err(const Mat & got, const Mat & want) {
  double scale = std::max(want.cwiseAbs().maxCoeff(), 1e-12);
  return (got - want).cwiseAbs().maxCoeff() / scale;
}

// Pinocchio fills only the upper triangle of crba's M and of computeABADerivatives' Minv.
static Mat symmetric_from_upper(Mat x) {
  x.triangularView<Eigen::StrictlyLower>() = x.transpose().triangularView<Eigen::StrictlyLower>();
  return x;
}

static bool check(Runner & r, const std::string & dir) {
  double e_id = 0, e_h = 0, e_b = 0, e_fd = 0, e_cfd = 0;
  for (const State & s : r.states.rows) {
    const pin::Model & m = r.bench.model;
    e_id = std::max(e_id, rel_err(pin::rnea(m, r.data, s.q, s.qd, s.qdd), s.tau));
    pin::crba(m, r.data, s.q);
    e_h = std::max(e_h, rel_err(symmetric_from_upper(r.data.M), s.h));
    e_b = std::max(e_b, rel_err(pin::nonLinearEffects(m, r.data, s.q, s.qd), s.bias));
    e_fd = std::max(e_fd, rel_err(pin::aba(m, r.data, s.q, s.qd, s.tau), s.qdd));
    if (r.states.closed) e_cfd = std::max(e_cfd, rel_err(r.constrained(s), s.qdd));
  }
  const double tol = 1e-8;
  bool ok = e_id < tol && e_h < tol && e_b < tol && e_fd < tol && e_cfd < tol;
  std::printf("%-14s nq=%d nv=%d %4zu states  max rel. difference: rnea %.1e  crba %.1e  nle %.1e"
              "  aba %.1e",
              r.name.c_str(), r.states.nq, r.states.nv, r.states.rows.size(), e_id, e_h, e_b, e_fd);
  if (r.states.closed) std::printf("  constraintDynamics %.1e", e_cfd);
  std::printf("  %s\n", ok ? "ok" : "MISMATCH");
  // cogdyn's derivatives and Coriolis matrix (open chains that have them; closed loops have
  // none), each matrix to 1e-9 relative to its largest entry.
  if (!r.states.derivatives) {
    if (!r.states.closed)
      std::printf("%-14s no derivative methods on the cogdyn side: derivatives not compared\n",
                  r.name.c_str());
    return ok;
  }
  const std::vector<Derivs> d = read_derivatives(dir, r.name, r.states.nv);
  if (d.size() != r.states.rows.size())
    throw std::runtime_error(r.name + ": " + std::to_string(d.size()) + " derivative rows for " +
                             std::to_string(r.states.rows.size()) + " states");
  double e_dq = 0, e_dv = 0, e_aq = 0, e_av = 0, e_minv = 0, e_c = 0;
  for (size_t i = 0; i < d.size(); ++i) {
    const State & s = r.states.rows[i];
    const pin::Model & m = r.bench.model;
    pin::computeRNEADerivatives(m, r.data, s.q, s.qd, s.qdd);
    e_dq = std::max(e_dq, rel_err(r.data.dtau_dq, d[i].dtau_dq));
    e_dv = std::max(e_dv, rel_err(r.data.dtau_dv, d[i].dtau_dqd));
    pin::computeABADerivatives(m, r.data, s.q, s.qd, s.tau);
    e_aq = std::max(e_aq, rel_err(r.data.ddq_dq, d[i].dqdd_dq));
    e_av = std::max(e_av, rel_err(r.data.ddq_dv, d[i].dqdd_dqd));
    e_minv = std::max(e_minv, rel_err(symmetric_from_upper(r.data.Minv), d[i].minv));
    e_c = std::max(e_c, rel_err(pin::computeCoriolisMatrix(m, r.data, s.q, s.qd), d[i].coriolis));
  }
  const double dtol = 1e-9;
  bool dok = e_dq < dtol && e_dv < dtol && e_aq < dtol && e_av < dtol && e_minv < dtol && e_c < dtol;
  std::printf("%-14s nv=%d %4zu states  max rel. difference: computeRNEADerivatives dq %.1e dv %.1e"
              "  computeABADerivatives dq %.1e dv %.1e Minv %.1e  computeCoriolisMatrix %.1e  %s\n",
              r.name.c_str(), r.states.nv, d.size(), e_dq, e_dv, e_aq, e_av, e_minv, e_c,
              dok ? "ok" : "MISMATCH");
  return ok && dok;
}

// Keeps the compiler from dropping or merging calls (same role as std::hint::black_box).
template<typename T>
static inline void escape(const T & x) {
  asm volatile("" : : "r"(&x) : "memory");
}

using Clock = std::chrono::steady_clock;

// One sample: REPS passes over all states, ns per call. Same structure as bench_timing.rs.
template<typename F>
static double sample(const F & f, const std::vector<State> & st, long reps) {
  auto t0 = Clock::now();
  for (long r = 0; r < reps; ++r)
    for (const State & s : st) f(s);
  auto t1 = Clock::now();
  return std::chrono::duration<double, std::nano>(t1 - t0).count() / double(reps * st.size());
}

// Target length of one sample (both sides).
static const double SAMPLE_NS = 2e6;

template<typename F>
static void time_one(std::ofstream & out, const std::string & model, const std::string & function,
                     const std::string & algorithm, const std::vector<State> & st, int samples,
                     const F & f) {
  sample(f, st, 1);  // warm-up
  double per = sample(f, st, 1);
  long reps = std::max(1L, long(SAMPLE_NS / (per * double(st.size()))));
  for (int i = 0; i < samples; ++i)
    out << model << ',' << function << ',' << algorithm << ',' << sample(f, st, reps) << '\n';
}

static void time_all(Runner & r, int samples, std::ofstream & out) {
  const pin::Model & m = r.bench.model;
  pin::Data & d = r.data;
  const auto & st = r.states.rows;
  // Closed loops: the cut tree's algorithms are compared with cogdyn's `tree_*` kernels.
  const std::string p = r.states.closed ? "tree_" : "";
  time_one(out, r.name, p + "inverse_dynamics", "rnea", st, samples,
           [&](const State & s) { escape(pin::rnea(m, d, s.q, s.qd, s.qdd)); });
  time_one(out, r.name, p + "mass_matrix", "crba", st, samples,
           [&](const State & s) { escape(pin::crba(m, d, s.q)); });
  time_one(out, r.name, p + "bias", "nonLinearEffects", st, samples,
           [&](const State & s) { escape(pin::nonLinearEffects(m, d, s.q, s.qd)); });
  time_one(out, r.name, p + "forward_dynamics", "aba", st, samples,
           [&](const State & s) { escape(pin::aba(m, d, s.q, s.qd, s.tau)); });
  if (r.states.derivatives) {
    // Open chains with derivatives (cogdyn's inverse_dynamics_derivatives returns dtau/dq and
    // dtau/dqd; computeRNEADerivatives also fills M = dtau/dqdd, its upper triangle).
    time_one(out, r.name, "inverse_dynamics_derivatives", "computeRNEADerivatives", st, samples,
             [&](const State & s) {
               pin::computeRNEADerivatives(m, d, s.q, s.qd, s.qdd);
               escape(d.dtau_dq);
               escape(d.dtau_dv);
             });
    time_one(out, r.name, "forward_dynamics_derivatives", "computeABADerivatives", st, samples,
             [&](const State & s) {
               pin::computeABADerivatives(m, d, s.q, s.qd, s.tau);
               escape(d.ddq_dq);
               escape(d.ddq_dv);
               escape(d.Minv);
             });
    time_one(out, r.name, "coriolis_matrix", "computeCoriolisMatrix", st, samples,
             [&](const State & s) { escape(pin::computeCoriolisMatrix(m, d, s.q, s.qd)); });
  }
  if (r.states.closed)
    time_one(out, r.name, "forward_dynamics", "constraintDynamics", st, samples,
             [&](const State & s) { escape(r.constrained(s)); });
}

// What Pinocchio's model is, to compare with the cogdyn definition by eye.
static void describe(const std::string & spec) {
  std::string name;
  Bench b = build(spec, name);
  const pin::Model & m = b.model;
  std::printf("%s: nq = %d, nv = %d, %zu loop constraint(s)\n", name.c_str(), m.nq, m.nv,
              b.loops.size());
  for (pin::JointIndex j = 1; j < (pin::JointIndex)m.njoints; ++j) {
    const pin::SE3 & p = m.jointPlacements[j];
    const pin::Inertia & in = m.inertias[j];
    const Eigen::Matrix3d i = in.inertia().matrix();
    std::printf("  %-24s %-10s parent %-3zu at [% .4f % .4f % .4f]  mass %.6g  com [% .5f % .5f % .5f]"
                "  I(com) xx yy zz xy xz yz [%.6g %.6g %.6g %.6g %.6g %.6g]\n",
                m.names[j].c_str(), m.joints[j].shortname().c_str(), (size_t)m.parents[j],
                p.translation()[0], p.translation()[1], p.translation()[2], in.mass(),
                in.lever()[0], in.lever()[1], in.lever()[2], i(0, 0), i(1, 1), i(2, 2), i(0, 1),
                i(0, 2), i(1, 2));
  }
}

int main(int argc, char ** argv) {
  try {
    std::string mode = argc > 1 ? argv[1] : "";
    if (mode == "describe" && argc >= 3) {
      for (int i = 2; i < argc; ++i) describe(argv[i]);
      return 0;
    }
    if (mode == "check" && argc >= 4) {
      bool ok = true;
      for (int i = 3; i < argc; ++i) {
        Runner r(argv[i], argv[2]);
        ok = check(r, argv[2]) && ok;
      }
      return ok ? 0 : 1;
    }
    if (mode == "time" && argc >= 6) {
      int samples = std::atoi(argv[3]);
      std::ofstream out(argv[4], std::ios::app);
      out.precision(6);
      for (int i = 5; i < argc; ++i) {
        Runner r(argv[i], argv[2]);
        time_all(r, samples, out);
      }
      return 0;
    }
    std::fprintf(stderr,
                 "usage: %s check DIR MODEL... | time DIR SAMPLES OUT.csv MODEL... |"
                 " describe MODEL...\n",
                 argv[0]);
    return 2;
  } catch (const std::exception & e) {
    std::fprintf(stderr, "pinocchio_bench: %s\n", e.what());
    return 1;
  }
}
