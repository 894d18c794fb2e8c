#!/usr/bin/env python3
"""Writes the Pinocchio reference fixtures of the floating-base (free-flyer) robots.

Run from the repository root:

    python3 scripts/pinocchio_floating_fixtures.py

Same bootstrap as scripts/pinocchio_fixtures.py (virtual environment target/pin-venv, the pinned
packages of scripts/requirements-fixtures.txt); copies the URDF files it uses into models/ and
writes tests/fixtures/pinocchio/<model>_floating.csv. Not run by CI: the fixtures are committed.

Models (all built with pinocchio.buildModelFromUrdf(path, pinocchio.JointModelFreeFlyer())):
- solo12: example-robot-data's `solo_description/robots/solo12.urdf` (BSD-3-Clause, copied to
  models/solo12.urdf), 12 revolute joints, frames (URDF links) FL_FOOT, FR_FOOT, HL_FOOT, HR_FOOT;
- panda_floating: models/panda.urdf with a free-flyer root, fingers locked at 0 with
  buildReducedModel exactly as scripts/pinocchio_fixtures.py does, frame `panda_hand_tcp`.
- talos_floating: example-robot-data's `talos_data/robots/talos_reduced.urdf` (Apache-2.0,
  copied to models/talos_reduced.urdf), 32 revolute joints, of which the two gripper joints
  gripper_left_joint and gripper_right_joint (every joint of the model whose name contains
  "gripper") are locked at 0 with buildReducedModel, leaving 30 (nq = 37, nv = 36); the twelve
  gripper joints of the file that carry a <mimic> element are type="fixed" and so are rigid in
  Pinocchio anyway. Frames (URDF links) left_sole_link, right_sole_link,
  gripper_left_base_link, gripper_right_base_link; metadata row `locked` lists the locked joints.
  Pinocchio numbers the joints depth-first with the children of a link in the order of their
  joint names (urdfdom's), so its order (`joints` row: legs, torso, arms, head) is not the file's
  definition order (torso, head, arms, legs); for solo12 and panda the two agree.

Conventions are Pinocchio's: q = [x, y, z, qx, qy, qz, qw, joints...] (position of the base
origin in the world, unit quaternion world <- base), v = [v_lin, omega, joint rates] with v_lin
and omega the base twist in BASE axes (v_lin: velocity of the base origin); nq = 7 + n,
nv = 6 + n; gravity [0, 0, -9.81]. The first six entries of tau/nle/g are the base wrench
(force then torque) in base axes. All matrices are row-major, entry (i, k) = d out_i / d in_k.

CSV rows: `state,quantity,values...` (two header lines); state -1 holds the metadata:
model, source, pinocchio, seed, states, nq, nv, root_link (URDF root link = the free-flyer's
body), base_joint (Pinocchio's name of the free-flyer, coordinates q[0:7], v[0:6]), joints (the
n joints after the free-flyer, in velocity order v[6:], free-flyer NOT included), frames,
frame_joints (parent joint of each frame), gravity, mass (total), params (toDynamicParameters
of each Pinocchio joint body in joint order starting with the free-flyer's body, 10 each:
m, mc, Ixx, Ixy, Iyy, Ixz, Iyz, Izz about the joint frame origin in joint axes), for
talos_floating locked (the joints locked at 0, not among `joints`), and for solo12
contact_frames.

Per state s = 0..7 (fixed seed): q (nq; position uniform in [-1, 1]^3, normalised Gaussian
quaternion, joints uniform in +-pi as in pinocchio_fixtures.py), v (nv, +-2), a (nv, +-4),
tau = rnea(q, v, a), M = crba(q) upper triangle mirrored (nv x nv, checked against rnea
columns), nle = nonLinearEffects(q, v), g = computeGeneralizedGravity(q), tau_in (nv, uniform in
+-2 for solo12, +-20 for panda_floating and talos_floating, base entries included),
qdd = aba(q, v, tau_in), kinetic, potential (1 each), com (3, world), Jcom (3 x nv),
hg = computeCentroidalMomentum(q, v) (6: linear then angular, world axes, about the CoM),
Ag = ccrba(q, v) (6 x nv), per frame F: pos_F (3, world), rot_F (3 x 3 world <- frame),
Jwa_F (6 x nv, LOCAL_WORLD_ALIGNED, linear then angular), Jl_F (6 x nv, LOCAL),
acc_F (6: getFrameClassicalAcceleration LOCAL_WORLD_ALIGNED after forwardKinematics(q, v, 0):
classical acceleration of the frame origin and angular acceleration, world axes, for a = 0,
i.e. constant base-frame twist and joint rates), integ = integrate(q, 0.1 v) (nq; the free-flyer
integrates on SE(3), i.e. exp6 of the base twist, not R3 x SO(3)), diff = difference(q, integ)
(nv), dtau_dq, dtau_dv (computeRNEADerivatives(q, v, a)), ddq_dq, ddq_dv, Minv
(computeABADerivatives(q, v, tau_in)), all nv x nv; the q derivatives are with respect to the
tangent perturbation dq in q' = integrate(q, dq) (checked here by finite differences);
C = computeCoriolisMatrix(q, v) (nv x nv; checked: C v = nle - g, and dM/dt - 2C skew with dM/dt
the central difference of crba along integrate(q, t v)).

Spherical joints (JointModelSpherical): two models built joint by joint in Python (no URDF: a
URDF has no ball joint), with the numbers of SPHERICAL_MODELS below; the script prints the
equivalent DSL definition, which tests/spherical.rs holds verbatim:
- spherical_chain: fixed base, revolute j1 (z) - spherical j2 - revolute j3 (y), frame `tip`;
- spherical_floating: a free-flyer `base` with two branches, spherical `shoulder` - revolute
  `elbow` (x) and spherical `hip` - revolute `knee` (y), frames `hand`, `foot`.
Joints are added in definition (body) order, which is depth-first, so crba is right. Rows as
above (q has 4 entries per spherical joint, unit quaternion [qx, qy, qz, qw], normalised Gaussian;
v 3, the child's angular velocity relative to the parent in the child frame; tau_in in +-5),
dtau_dq and ddq_dq checked against central differences along integrate(q, dq), no contact rows,
and `joints` listing every joint after the universe (the free-flyer included) and `joint_nq`,
`joint_nv` their sizes. File: tests/fixtures/pinocchio/<model>.csv.

solo12 only, per state: contact_q (nq), contact_v (nv), contact_tau (nv, zero on the base),
contact_ddq (nv), contact_lambda (12) from constraintDynamics with the four feet as 3-D point
contacts (RigidConstraintModel CONTACT_3D on the foot's parent joint at the foot frame's
placement, LOCAL_WORLD_ALIGNED). State 0 is the SRDF `standing` pose at rest with the joint
torques that hold it still (contact_ddq = 0 up to rounding: compare it with an absolute
tolerance); states 1..7 use that state's q and v and random joint torques. lambda is, per foot
in contact_frames order, the force applied BY the environment ON the robot at the foot point, in
world axes: M ddq + nle = tau + J^T lambda and J ddq + Jdot v = 0 (J the stacked linear rows of
the LOCAL_WORLD_ALIGNED foot Jacobians); the standing state gives lambda_z > 0 on every foot.
"""

import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

from pinocchio_fixtures import SEED, STATES, num, robots_dir

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VENV = os.path.join(ROOT, "target", "pin-venv")
PY = os.path.join(VENV, "bin", "python")

FEET = ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"]
# example-robot-data's solo.srdf, group_state `standing`.
STANDING = {
    "FL_HAA": 0.1, "FL_HFE": 0.8, "FL_KFE": -1.6,
    "FR_HAA": -0.1, "FR_HFE": 0.8, "FR_KFE": -1.6,
    "HL_HAA": 0.1, "HL_HFE": -0.8, "HL_KFE": 1.6,
    "HR_HAA": -0.1, "HR_HFE": -0.8, "HR_KFE": 1.6,
}
STANDING_HEIGHT = 0.235
TALOS_FRAMES = ["left_sole_link", "right_sole_link", "gripper_left_base_link",
                "gripper_right_base_link"]


def bootstrap():
    """Re-runs this script inside the venv, creating it first if needed."""
    if not os.path.exists(PY):
        subprocess.check_call([sys.executable, "-m", "venv", VENV])
    subprocess.check_call(
        [PY, "-m", "pip", "install", "-q", "-r",
         os.path.join(ROOT, "scripts", "requirements-fixtures.txt")]
    )
    os.execv(PY, [PY, os.path.abspath(__file__), "--in-venv"])


def fail(message):
    raise SystemExit("pinocchio_floating_fixtures.py: " + message)


def close(a, b, tol, what):
    """Aborts unless ‖a − b‖∞ ≤ tol max(1, ‖b‖∞)."""
    import numpy as np

    a, b = np.asarray(a, float), np.asarray(b, float)
    err = np.max(np.abs(a - b)) if a.size else 0.0
    scale = max(1.0, np.max(np.abs(b)) if b.size else 0.0)
    if not err <= tol * scale:
        fail(f"{what}: differs by {err:.3e} (tolerance {tol * scale:.3e})")


def urdf_report(path):
    """Root link, joints and inertia check of a URDF file, read with ElementTree."""
    import numpy as np

    robot = ET.parse(path).getroot()
    links = [l.get("name") for l in robot.findall("link")]
    joints = robot.findall("joint")
    children = {j.find("child").get("link") for j in joints}
    roots = [l for l in links if l not in children]
    print("  URDF", os.path.relpath(path, ROOT), ": root link", roots)
    print("  joints:", ", ".join(f"{j.get('name')} ({j.get('type')})" for j in joints))
    for l in robot.findall("link"):
        i = l.find("inertial")
        if i is None:
            print("  link", l.get("name"), "has no <inertial>")
            continue
        mass = float(i.find("mass").get("value"))
        t = {k: float(v) for k, v in i.find("inertia").attrib.items()}
        tensor = np.array([
            [t["ixx"], t["ixy"], t["ixz"]],
            [t["ixy"], t["iyy"], t["iyz"]],
            [t["ixz"], t["iyz"], t["izz"]],
        ])
        ev = np.linalg.eigvalsh(tensor)
        triangle = ev[0] + ev[1] >= ev[2] * (1 - 1e-9)
        if mass <= 0 or ev[0] <= 0 or not triangle:
            print(f"  link {l.get('name')}: mass {mass}, inertia eigenvalues {ev}"
                  f"{'' if triangle else ' (violates the triangle inequality)'}")
    return roots


def random_q(rng, model):
    import numpy as np

    q = np.empty(model.nq)
    q[:3] = rng.uniform(-1.0, 1.0, 3)
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)
    q[7:] = rng.uniform(-np.pi, np.pi, model.nq - 7)
    return q


def tangent_jacobian(model, f, q, h=1e-6):
    """Central differences of f(integrate(q, dq)) at dq = 0, one column per tangent direction."""
    import numpy as np
    import pinocchio as pin

    cols = []
    for k in range(model.nv):
        e = np.zeros(model.nv)
        e[k] = h
        cols.append((f(pin.integrate(model, q, e)) - f(pin.integrate(model, q, -e))) / (2 * h))
    return np.array(cols).T


def contact_setup(model, frames):
    import pinocchio as pin

    cms = pin.StdVec_RigidConstraintModel()
    for name in frames:
        fr = model.frames[model.getFrameId(name)]
        cms.append(pin.RigidConstraintModel(
            pin.ContactType.CONTACT_3D, model, fr.parentJoint, fr.placement,
            pin.ReferenceFrame.LOCAL_WORLD_ALIGNED))
    cds = pin.StdVec_RigidConstraintData()
    for c in cms:
        cds.append(c.createData())
    return cms, cds


def contact_solve(model, frames, q, v, tau):
    """constraintDynamics, checked against a KKT solve from M, nle, J and J̇v and Newton's law."""
    import numpy as np
    import pinocchio as pin

    data = model.createData()
    cms, cds = contact_setup(model, frames)
    pin.initConstraintDynamics(model, data, cms, cds)
    ddq = np.array(pin.constraintDynamics(model, data, q, v, tau, cms, cds))
    lam = np.array(data.lambda_c)

    d = model.createData()
    m = pin.crba(model, d, q)
    m = np.triu(m) + np.triu(m, 1).T
    nle = np.array(pin.nonLinearEffects(model, d, q, v))
    pin.computeJointJacobians(model, d, q)
    pin.updateFramePlacements(model, d)
    fids = [model.getFrameId(f) for f in frames]
    jac = np.vstack([pin.getFrameJacobian(model, d, f, pin.LOCAL_WORLD_ALIGNED)[:3] for f in fids])
    pin.forwardKinematics(model, d, q, v, np.zeros(model.nv))
    drift = np.concatenate(
        [pin.getFrameClassicalAcceleration(model, d, f, pin.LOCAL_WORLD_ALIGNED).linear
         for f in fids])
    nc = jac.shape[0]
    kkt = np.block([[m, -jac.T], [jac, np.zeros((nc, nc))]])
    sol = np.linalg.solve(kkt, np.concatenate([tau - nle, -drift]))
    close(ddq, sol[:model.nv], 1e-9, "constraintDynamics ddq vs KKT")
    close(lam, sol[model.nv:], 1e-9, "constraintDynamics lambda vs KKT (M ddq + nle = tau + J^T lambda)")
    # Newton: the feet forces are the only external forces besides gravity.
    pin.centerOfMass(model, d, q, v, ddq)
    mass = pin.computeTotalMass(model)
    close(lam.reshape(-1, 3).sum(axis=0), mass * (d.acom[0] - model.gravity.linear), 1e-9,
          "sum of lambda vs m (com acceleration - gravity)")
    return ddq, lam


def standing(model):
    import numpy as np
    import pinocchio as pin

    q = pin.neutral(model)
    q[2] = STANDING_HEIGHT
    for name, x in STANDING.items():
        q[model.joints[model.getJointId(name)].idx_q] = x
    return q


def static_torque(model, frames, q):
    """Joint torques (zero on the base) holding q still on its feet, and the feet forces."""
    import numpy as np
    import pinocchio as pin

    d = model.createData()
    g = np.array(pin.computeGeneralizedGravity(model, d, q))
    pin.computeJointJacobians(model, d, q)
    pin.updateFramePlacements(model, d)
    jac = np.vstack([pin.getFrameJacobian(model, d, model.getFrameId(f), pin.LOCAL_WORLD_ALIGNED)[:3]
                     for f in frames])
    # g = tau + J^T lambda with tau_base = 0: the base rows fix lambda (least norm).
    lam = np.linalg.lstsq(jac[:, :6].T, g[:6], rcond=None)[0]
    close(jac[:, :6].T @ lam, g[:6], 1e-12, "static feet forces")
    tau = g - jac.T @ lam
    tau[:6] = 0.0
    return tau, lam


def write(name, model, frames, source, root_link, contact_frames=None,
          tau_range=20.0, locked=None):
    import numpy as np
    import pinocchio as pin

    if model.joints[1].shortname() != "JointModelFreeFlyer" or model.joints[1].idx_v != 0:
        fail(name + ": joint 1 is not the free-flyer")
    if any(model.joints[i].nq != 1 or model.joints[i].nv != 1 for i in range(2, model.njoints)):
        fail(name + ": only 1-dof joints after the free-flyer")
    data = model.createData()
    rng = np.random.default_rng(SEED)
    fids = [model.getFrameId(f) for f in frames]
    for f, fid in zip(frames, fids):
        if fid >= len(model.frames) or model.frames[fid].type != pin.FrameType.BODY:
            fail(f"{name}: frame {f} is not a body (URDF link) frame")
    mass = pin.computeTotalMass(model)
    nv = model.nv
    rows = [
        ["-1", "model", name],
        ["-1", "source", source],
        ["-1", "pinocchio", pin.__version__],
        ["-1", "seed", str(SEED)],
        ["-1", "states", str(STATES)],
        ["-1", "nq", str(model.nq)],
        ["-1", "nv", str(nv)],
        ["-1", "root_link", root_link],
        ["-1", "base_joint", model.names[1]],
        ["-1", "joints"] + [model.names[i] for i in range(2, model.njoints)],
        ["-1", "frames"] + frames,
        ["-1", "frame_joints"] + [model.names[model.frames[f].parentJoint] for f in fids],
        ["-1", "gravity"] + [num(x) for x in model.gravity.linear],
        ["-1", "mass", num(mass)],
        ["-1", "params"]
        + [num(x) for i in range(1, model.njoints)
           for x in model.inertias[i].toDynamicParameters()],
    ]
    if locked is not None:
        rows.append(["-1", "locked"] + locked)
    if contact_frames:
        rows.append(["-1", "contact_frames"] + contact_frames)
    zero = np.zeros(nv)
    for s in range(STATES):
        q = random_q(rng, model)
        v = rng.uniform(-2.0, 2.0, nv)
        a = rng.uniform(-4.0, 4.0, nv)
        tau_in = rng.uniform(-tau_range, tau_range, nv)
        out = []

        tau = np.array(pin.rnea(model, data, q, v, a))
        m = np.array(pin.crba(model, data, q))
        m = np.triu(m) + np.triu(m, 1).T
        # Pinocchio 4.1's crba is wrong for joints out of depth-first order: check it.
        g0 = np.array(pin.rnea(model, data, q, zero, zero))
        cols = np.array([pin.rnea(model, data, q, zero, e) - g0 for e in np.eye(nv)]).T
        if np.max(np.abs(cols - m)) > 1e-10:
            fail(f"{name}: crba differs from the rnea columns by {np.max(np.abs(cols - m)):.3e}")
        nle = np.array(pin.nonLinearEffects(model, data, q, v))
        g = np.array(pin.computeGeneralizedGravity(model, data, q))
        close(g, g0, 1e-12, "gravity vs rnea(q, 0, 0)")
        qdd = np.array(pin.aba(model, data, q, v, tau_in))
        close(m @ qdd + nle, tau_in, 1e-10, "aba")
        ke = pin.computeKineticEnergy(model, data, q, v)
        close(ke, 0.5 * v @ m @ v, 1e-12, "kinetic energy")
        pe = pin.computePotentialEnergy(model, data, q)
        com = np.array(pin.centerOfMass(model, data, q))
        close(pe, -mass * model.gravity.linear @ com, 1e-12, "potential energy")
        jcom = np.array(pin.jacobianCenterOfMass(model, data, q))
        ag = np.array(pin.ccrba(model, data, q, v))
        hg_f = pin.computeCentroidalMomentum(model, data, q, v)
        hg = np.concatenate([hg_f.linear, hg_f.angular])
        close(ag @ v, hg, 1e-12, "Ag v vs hg")
        close(ag[:3] / mass, jcom, 1e-12, "Ag linear rows vs m Jcom")
        out += [("q", q), ("v", v), ("a", a), ("tau", tau), ("M", m), ("nle", nle), ("g", g),
                ("tau_in", tau_in), ("qdd", qdd), ("kinetic", [ke]), ("potential", [pe]),
                ("com", com), ("Jcom", jcom), ("hg", hg), ("Ag", ag)]

        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        per_frame = {}
        for f, fid in zip(frames, fids):
            oMf = data.oMf[fid]
            per_frame[f] = [
                ("pos_" + f, np.array(oMf.translation)),
                ("rot_" + f, np.array(oMf.rotation)),
                ("Jwa_" + f, np.array(pin.getFrameJacobian(model, data, fid,
                                                           pin.LOCAL_WORLD_ALIGNED))),
                ("Jl_" + f, np.array(pin.getFrameJacobian(model, data, fid, pin.LOCAL))),
            ]
        pin.forwardKinematics(model, data, q, v, zero)
        for f, fid in zip(frames, fids):
            acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            acc = np.concatenate([acc.linear, acc.angular])
            # Second difference of the origin along the constant-twist curve integrate(q, t v).
            h = 1e-4
            dpos = []
            for t in (-h, 0.0, h):
                dd = model.createData()
                pin.framesForwardKinematics(model, dd, pin.integrate(model, q, t * v))
                dpos.append(np.array(dd.oMf[fid].translation))
            close(acc[:3], (dpos[0] - 2 * dpos[1] + dpos[2]) / h**2, 1e-5,
                  f"{name} acc_{f} vs finite differences")
            per_frame[f].append(("acc_" + f, acc))
            out += per_frame[f]

        integ = np.array(pin.integrate(model, q, 0.1 * v))
        diff = np.array(pin.difference(model, q, integ))
        close(diff, 0.1 * v, 1e-12, "difference(q, integrate(q, 0.1 v))")
        out += [("integ", integ), ("diff", diff)]

        # The bindings return views of `data`, which the next algorithm overwrites: copy.
        dtau_dq, dtau_dv, _ = [np.array(x) for x in
                               pin.computeRNEADerivatives(model, data, q, v, a)]
        ddq_dq, ddq_dv, minv = [np.array(x) for x in
                                pin.computeABADerivatives(model, data, q, v, tau_in)]
        minv = np.triu(minv) + np.triu(minv, 1).T
        close(minv @ m, np.eye(nv), 1e-8, "Minv")
        fd = tangent_jacobian(
            model, lambda qq: pin.rnea(model, model.createData(), qq, v, a), q)
        close(dtau_dq, fd, 1e-6, f"{name} dtau_dq vs finite differences")
        fd = tangent_jacobian(
            model, lambda qq: pin.aba(model, model.createData(), qq, v, tau_in), q)
        close(ddq_dq, fd, 1e-6, f"{name} ddq_dq vs finite differences")
        h = 1e-6
        fd = np.array([pin.rnea(model, model.createData(), q, v + h * e, a)
                       - pin.rnea(model, model.createData(), q, v - h * e, a)
                       for e in np.eye(nv)]).T / (2 * h)
        close(dtau_dv, fd, 1e-6, f"{name} dtau_dv vs finite differences")
        fd = np.array([pin.aba(model, model.createData(), q, v + h * e, tau_in)
                       - pin.aba(model, model.createData(), q, v - h * e, tau_in)
                       for e in np.eye(nv)]).T / (2 * h)
        close(ddq_dv, fd, 1e-6, f"{name} ddq_dv vs finite differences")
        out += [("dtau_dq", dtau_dq), ("dtau_dv", dtau_dv), ("ddq_dq", ddq_dq),
                ("ddq_dv", ddq_dv), ("Minv", minv)]
        out.append(("C", coriolis(model, q, v, m, nle, g)))

        if contact_frames:
            if s == 0:
                cq, cv = standing(model), zero.copy()
                ctau, lam_static = static_torque(model, contact_frames, cq)
            else:
                cq, cv = q, v
                ctau = np.concatenate([np.zeros(6), rng.uniform(-tau_range, tau_range, nv - 6)])
            cddq, lam = contact_solve(model, contact_frames, cq, cv, ctau)
            if s == 0:
                close(cddq, zero, 1e-10, "standing: contact ddq")
                close(lam, lam_static, 1e-9, "standing: feet forces")
                if not np.all(lam.reshape(-1, 3)[:, 2] > 0):
                    fail("standing: lambda_z not positive on every foot")
                print(f"  standing: lambda_z per foot {lam.reshape(-1, 3)[:, 2]}, "
                      f"sum {lam.reshape(-1, 3)[:, 2].sum():.6f} = m g {mass * 9.81:.6f}")
            out += [("contact_q", cq), ("contact_v", cv), ("contact_tau", ctau),
                    ("contact_ddq", cddq), ("contact_lambda", lam)]

        for key, val in out:
            rows.append([str(s), key] + [num(x) for x in np.asarray(val).reshape(-1)])
    stem = name if name.endswith("_floating") else name + "_floating"
    path = os.path.join(ROOT, "tests", "fixtures", "pinocchio", stem + ".csv")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        f.write("# Generated by scripts/pinocchio_floating_fixtures.py; do not edit.\n")
        f.write("state,quantity,values...\n")
        for r in rows:
            f.write(",".join(r) + "\n")
    print(f"wrote {os.path.relpath(path, ROOT)}: nq = {model.nq}, nv = {nv}, "
          f"mass = {mass:.6f}, frames = {frames}")


# Spherical models: links (mass, cog, inertia [ixx, ixy, ixz, iyy, iyz, izz] about the cog,
# link frame) and joints (kind, parent, child, xyz, rpy, axis) in definition order; frames
# (name, link, xyz, rpy). Placements follow URDF: T(xyz) Rz(yaw) Ry(pitch) Rx(roll).
SPHERICAL_MODELS = {
    "spherical_chain": {
        "floating": False,
        "links": [
            ("l1", 1.2, [0.02, -0.01, 0.15], [0.011, 0.0012, -0.0008, 0.013, 0.0005, 0.009]),
            ("l2", 0.8, [0.1, 0.02, -0.03], [0.004, -0.0003, 0.0002, 0.006, 0.0004, 0.005]),
            ("l3", 0.5, [0.0, 0.03, -0.12], [0.003, 0.0001, -0.0002, 0.0025, 0.0003, 0.002]),
        ],
        "joints": [
            ("j1", "revolute", None, "l1", [0.0, 0.0, 0.1], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
            ("j2", "spherical", "l1", "l2", [0.05, 0.02, 0.3], [0.2, -0.1, 0.3], None),
            ("j3", "revolute", "l2", "l3", [0.25, 0.0, -0.05], [0.0, 0.3, 0.0], [0.0, 1.0, 0.0]),
        ],
        "frames": [("tip", "l3", [0.0, 0.05, -0.2], [0.1, 0.2, -0.3])],
    },
    "spherical_floating": {
        "floating": True,
        "links": [
            ("base", 3.0, [0.01, 0.0, 0.02], [0.05, 0.001, 0.0, 0.06, -0.002, 0.04]),
            ("upper", 1.0, [0.0, 0.0, -0.15], [0.01, 0.0, 0.0005, 0.012, 0.0, 0.003]),
            ("lower", 0.6, [0.0, 0.01, -0.12], [0.005, 0.0002, 0.0, 0.005, 0.0001, 0.001]),
            ("leg", 0.9, [0.0, 0.0, -0.1], [0.008, 0.0, 0.0, 0.008, 0.0, 0.002]),
            ("shin", 0.4, [0.0, 0.0, -0.1], [0.003, 0.0, 0.0, 0.003, 0.0, 0.0005]),
        ],
        "joints": [
            ("root", "free", None, "base", None, None, None),
            ("shoulder", "spherical", "base", "upper", [0.1, 0.15, 0.05], [0.3, 0.0, -0.2], None),
            ("elbow", "revolute", "upper", "lower", [0.0, 0.0, -0.3], [0.0, 0.0, 0.0],
             [1.0, 0.0, 0.0]),
            ("hip", "spherical", "base", "leg", [0.0, -0.1, -0.1], [0.0, 0.0, 0.5], None),
            ("knee", "revolute", "leg", "shin", [0.0, 0.0, -0.25], [0.0, 0.0, 0.0],
             [0.0, 1.0, 0.0]),
        ],
        "frames": [("hand", "lower", [0.0, 0.0, -0.25], [0.0, 0.0, 0.0]),
                   ("foot", "shin", [0.02, 0.0, -0.22], [0.0, 0.1, 0.0])],
    },
}


def placement(xyz, rpy):
    import numpy as np
    import pinocchio as pin

    return pin.SE3(pin.rpy.rpyToMatrix(np.array(rpy)), np.array(xyz))


def spherical_model(spec):
    """The Pinocchio model of a SPHERICAL_MODELS entry, and its DSL text."""
    import numpy as np
    import pinocchio as pin

    model = pin.Model()
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    links = {l[0]: l for l in spec["links"]}
    joint_of = {}
    fmt = lambda v: "[" + ", ".join(repr(float(x)) for x in v) + "]"
    dsl = ["spatial;", "gravity: [0.0, 0.0, -9.81];"]
    for name, mass, cog, i in spec["links"]:
        dsl.append(f"link {name} {{ mass: {mass!r}, cog: {fmt(cog)}, inertia: {fmt(i)} }}")
    for name, kind, parent, child, xyz, rpy, axis in spec["joints"]:
        pid = 0 if parent is None else joint_of[parent]
        if kind == "free":
            jm, pl = pin.JointModelFreeFlyer(), pin.SE3.Identity()
            dsl.append(f"joint {name}: free {{ child: {child} }}")
        else:
            pl = placement(xyz, rpy)
            where = f"parent: {parent or 'ground'}, child: {child}, xyz: {fmt(xyz)}, rpy: {fmt(rpy)}"
            if kind == "spherical":
                jm = pin.JointModelSpherical()
                dsl.append(f"joint {name}: spherical {{ {where} }}")
            else:
                jm = pin.JointModelRevoluteUnaligned(np.array(axis, float))
                dsl.append(f"joint {name}: revolute {{ {where}, axis: {fmt(axis)} }}")
        jid = model.addJoint(pid, jm, pl, name)
        _, mass, cog, i = links[child]
        tensor = np.array([[i[0], i[1], i[2]], [i[1], i[3], i[4]], [i[2], i[4], i[5]]])
        model.appendBodyToJoint(jid, pin.Inertia(mass, np.array(cog), tensor), pin.SE3.Identity())
        model.addFrame(pin.Frame(child, jid, 0, pin.SE3.Identity(), pin.FrameType.BODY))
        joint_of[child] = jid
    for name, link, xyz, rpy in spec["frames"]:
        jid = joint_of[link]
        model.addFrame(pin.Frame(name, jid, model.getFrameId(link), placement(xyz, rpy),
                                 pin.FrameType.OP_FRAME))
        dsl.append(f"frame {name} {{ link: {link}, xyz: {fmt(xyz)}, rpy: {fmt(rpy)} }}")
    return model, dsl


def coriolis(model, q, v, m, nle, g):
    """computeCoriolisMatrix(q, v), checked: C v = nle - g, and Mdot - 2C skew-symmetric with
    Mdot the central difference of crba along the motion integrate(q, t v)."""
    import numpy as np
    import pinocchio as pin

    c = np.array(pin.computeCoriolisMatrix(model, model.createData(), q, v))
    close(c @ v, nle - g, 1e-10, "C v vs nle - g")
    h = 1e-6
    mm = []
    for t in (-h, h):
        x = np.array(pin.crba(model, model.createData(), pin.integrate(model, q, t * v)))
        mm.append(np.triu(x) + np.triu(x, 1).T)
    mdot = (mm[1] - mm[0]) / (2 * h)
    close(mdot - 2 * c + (mdot - 2 * c).T, np.zeros_like(c), 1e-6, "Mdot - 2C skew")
    return c


def random_q_any(rng, model):
    """Uniform joints in +-pi, positions in [-1, 1]^3, normalised Gaussian quaternions."""
    import numpy as np

    q = np.empty(model.nq)
    for j in model.joints[1:]:
        k = j.idx_q
        if j.shortname() == "JointModelFreeFlyer":
            q[k:k + 3] = rng.uniform(-1.0, 1.0, 3)
            quat = rng.normal(size=4)
            q[k + 3:k + 7] = quat / np.linalg.norm(quat)
        elif j.shortname() == "JointModelSpherical":
            quat = rng.normal(size=4)
            q[k:k + 4] = quat / np.linalg.norm(quat)
        else:
            q[k] = rng.uniform(-np.pi, np.pi)
    return q


def write_spherical(name, spec):
    import numpy as np
    import pinocchio as pin

    model, dsl = spherical_model(spec)
    data = model.createData()
    rng = np.random.default_rng(SEED)
    frames = [f[0] for f in spec["frames"]]
    fids = [model.getFrameId(f) for f in frames]
    mass = pin.computeTotalMass(model)
    nv = model.nv
    print("  DSL:\n    " + "\n    ".join(dsl))
    rows = [
        ["-1", "model", name],
        ["-1", "source", "built in scripts/pinocchio_floating_fixtures.py (SPHERICAL_MODELS)"],
        ["-1", "pinocchio", pin.__version__],
        ["-1", "seed", str(SEED)],
        ["-1", "states", str(STATES)],
        ["-1", "nq", str(model.nq)],
        ["-1", "nv", str(nv)],
        ["-1", "joints"] + [model.names[i] for i in range(1, model.njoints)],
        ["-1", "joint_nq"] + [str(model.joints[i].nq) for i in range(1, model.njoints)],
        ["-1", "joint_nv"] + [str(model.joints[i].nv) for i in range(1, model.njoints)],
        ["-1", "frames"] + frames,
        ["-1", "mass", num(mass)],
        ["-1", "params"]
        + [num(x) for i in range(1, model.njoints)
           for x in model.inertias[i].toDynamicParameters()],
    ]
    zero = np.zeros(nv)
    for s in range(STATES):
        q = random_q_any(rng, model)
        v = rng.uniform(-2.0, 2.0, nv)
        a = rng.uniform(-4.0, 4.0, nv)
        tau_in = rng.uniform(-5.0, 5.0, nv)
        tau = np.array(pin.rnea(model, data, q, v, a))
        m = np.array(pin.crba(model, data, q))
        m = np.triu(m) + np.triu(m, 1).T
        g0 = np.array(pin.rnea(model, data, q, zero, zero))
        cols = np.array([pin.rnea(model, data, q, zero, e) - g0 for e in np.eye(nv)]).T
        close(m, cols, 1e-10, f"{name}: crba vs rnea columns")
        nle = np.array(pin.nonLinearEffects(model, data, q, v))
        g = np.array(pin.computeGeneralizedGravity(model, data, q))
        close(g, g0, 1e-12, "gravity vs rnea(q, 0, 0)")
        qdd = np.array(pin.aba(model, data, q, v, tau_in))
        close(m @ qdd + nle, tau_in, 1e-10, "aba")
        ke = pin.computeKineticEnergy(model, data, q, v)
        close(ke, 0.5 * v @ m @ v, 1e-12, "kinetic energy")
        pe = pin.computePotentialEnergy(model, data, q)
        com = np.array(pin.centerOfMass(model, data, q))
        close(pe, -mass * model.gravity.linear @ com, 1e-12, "potential energy")
        jcom = np.array(pin.jacobianCenterOfMass(model, data, q))
        ag = np.array(pin.ccrba(model, data, q, v))
        hg_f = pin.computeCentroidalMomentum(model, data, q, v)
        hg = np.concatenate([hg_f.linear, hg_f.angular])
        close(ag @ v, hg, 1e-12, "Ag v vs hg")
        out = [("q", q), ("v", v), ("a", a), ("tau", tau), ("M", m), ("nle", nle), ("g", g),
               ("tau_in", tau_in), ("qdd", qdd), ("kinetic", [ke]), ("potential", [pe]),
               ("com", com), ("Jcom", jcom), ("hg", hg), ("Ag", ag)]
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        per_frame = {}
        for f, fid in zip(frames, fids):
            oMf = data.oMf[fid]
            per_frame[f] = [
                ("pos_" + f, np.array(oMf.translation)),
                ("rot_" + f, np.array(oMf.rotation)),
                ("Jwa_" + f, np.array(pin.getFrameJacobian(model, data, fid,
                                                           pin.LOCAL_WORLD_ALIGNED))),
                ("Jl_" + f, np.array(pin.getFrameJacobian(model, data, fid, pin.LOCAL))),
            ]
        pin.forwardKinematics(model, data, q, v, zero)
        for f, fid in zip(frames, fids):
            acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            per_frame[f].append(("acc_" + f, np.concatenate([acc.linear, acc.angular])))
            out += per_frame[f]
        integ = np.array(pin.integrate(model, q, 0.1 * v))
        diff = np.array(pin.difference(model, q, integ))
        close(diff, 0.1 * v, 1e-12, "difference(q, integrate(q, 0.1 v))")
        out += [("integ", integ), ("diff", diff)]
        dtau_dq, dtau_dv, _ = [np.array(x) for x in
                               pin.computeRNEADerivatives(model, data, q, v, a)]
        ddq_dq, ddq_dv, minv = [np.array(x) for x in
                                pin.computeABADerivatives(model, data, q, v, tau_in)]
        minv = np.triu(minv) + np.triu(minv, 1).T
        close(minv @ m, np.eye(nv), 1e-8, "Minv")
        fd = tangent_jacobian(
            model, lambda qq: pin.rnea(model, model.createData(), qq, v, a), q)
        close(dtau_dq, fd, 1e-6, f"{name} dtau_dq vs finite differences")
        fd = tangent_jacobian(
            model, lambda qq: pin.aba(model, model.createData(), qq, v, tau_in), q)
        close(ddq_dq, fd, 1e-6, f"{name} ddq_dq vs finite differences")
        out += [("dtau_dq", dtau_dq), ("dtau_dv", dtau_dv), ("ddq_dq", ddq_dq),
                ("ddq_dv", ddq_dv), ("Minv", minv)]
        out.append(("C", coriolis(model, q, v, m, nle, g)))
        for key, val in out:
            rows.append([str(s), key] + [num(x) for x in np.asarray(val).reshape(-1)])
    path = os.path.join(ROOT, "tests", "fixtures", "pinocchio", name + ".csv")
    with open(path, "w") as f:
        f.write("# Generated by scripts/pinocchio_floating_fixtures.py; do not edit.\n")
        f.write("state,quantity,values...\n")
        for r in rows:
            f.write(",".join(r) + "\n")
    print(f"wrote {os.path.relpath(path, ROOT)}: nq = {model.nq}, nv = {nv}, mass = {mass:.6f}")


def main():
    import pinocchio as pin

    for name, spec in SPHERICAL_MODELS.items():
        print(name + ":")
        write_spherical(name, spec)
    if "--spherical-only" in sys.argv:
        return

    models = os.path.join(ROOT, "models")
    # The URDF file the Rust tests read is a copy of the very file Pinocchio loads.
    shutil.copyfile(os.path.join(robots_dir(), "solo_description", "robots", "solo12.urdf"),
                    os.path.join(models, "solo12.urdf"))

    print("solo12:")
    path = os.path.join(models, "solo12.urdf")
    (root,) = urdf_report(path)
    solo = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())
    write("solo12", solo, FEET,
          "example-robot-data solo_description/robots/solo12.urdf; free-flyer root", root,
          contact_frames=FEET, tau_range=2.0)

    print("panda_floating:")
    path = os.path.join(models, "panda.urdf")
    (root,) = urdf_report(path)
    panda = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())
    lock = [panda.getJointId(n) for n in ("panda_finger_joint1", "panda_finger_joint2")]
    reduced = pin.buildReducedModel(panda, lock, pin.neutral(panda))
    write("panda_floating", reduced, ["panda_hand_tcp"],
          "example-robot-data panda_description/urdf/panda.urdf; free-flyer root; "
          "fingers locked at 0", root)

    print("talos_floating:")
    shutil.copyfile(os.path.join(robots_dir(), "talos_data", "robots", "talos_reduced.urdf"),
                    os.path.join(models, "talos_reduced.urdf"))
    path = os.path.join(models, "talos_reduced.urdf")
    (root,) = urdf_report(path)
    talos = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())
    # Every Pinocchio joint whose name contains "gripper" (the twelve gripper joints of the file
    # that carry <mimic> are type="fixed", so they are no joints of the model).
    locked = [talos.names[i] for i in range(2, talos.njoints) if "gripper" in talos.names[i]]
    moving = [j.get("name") for j in ET.parse(path).getroot().findall("joint")
              if "gripper" in j.get("name") and j.get("type") != "fixed"]
    if locked != moving or locked != ["gripper_left_joint", "gripper_right_joint"]:
        fail(f"talos: gripper joints {locked} (URDF, not fixed: {moving})")
    reduced = pin.buildReducedModel(talos, [talos.getJointId(n) for n in locked],
                                    pin.neutral(talos))
    write("talos_floating", reduced, TALOS_FRAMES,
          "example-robot-data talos_data/robots/talos_reduced.urdf; free-flyer root; "
          "gripper joints locked at 0", root, locked=locked)


if __name__ == "__main__":
    if "--in-venv" not in sys.argv:
        bootstrap()
    else:
        main()
