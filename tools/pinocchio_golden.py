#!/usr/bin/env python3
"""Golden values of rigid-body dynamics from Pinocchio, for `optimizer/tests/golden.rs`.

Usage:
    python3 tools/pinocchio_golden.py URDF OUT.json [--states 24] [--seed 1]
        [--frames heel_r,toe_r,...] [--contacts NAME=FRAME:KIND[,FRAME:KIND...]]... [--gains KP,KD]
        [--translation-bound 1]

The model is built exactly as the Rust side builds it: `pin.buildModelFromUrdf(URDF, pin.JointModelFreeFlyer())`.
At N random states (q from `pin.randomConfiguration` with the free-flyer translation bounded to [-B, B]^3, B = 1
unless --translation-bound, and the joints within their URDF limits; v, a, tau standard normal from a seeded numpy
generator) it records, with full double precision:

- placements oMf, LOCAL and LOCAL_WORLD_ALIGNED Jacobians, LOCAL velocity, LOCAL spatial and classical
  acceleration (with the state's a) of the listed frames;
- the centre of mass, its velocity and Jacobian; rnea(q, v, a); M (crba, symmetrized); nle; g; aba(q, v, tau);
- for each named contact set (with the condition number of J M⁻¹ Jᵀ, which bounds the attainable agreement),
  Crocoddyl-convention contact dynamics (LOCAL frames, Baumgarte gains) solved as a
  KKT system in numpy, and impulse dynamics (restitution 0, and 0.3 on every fourth state); both are cross-checked
  against `pin.forwardDynamics` / `pin.impulseDynamics` (the script fails if they disagree).

Matrices are stored row-major and flattened; a placement is {"rotation": 9 row-major, "translation": 3}; motions
are [linear; angular]; q keeps Pinocchio's layout (base quaternion x, y, z, w).
"""

import argparse
import json
import os
import sys

import numpy as np
import pinocchio as pin

# The default frames and contact sets suit the fixture `toy_humanoid.urdf`; pass --frames / --contacts otherwise.
DEFAULT_FRAMES = ["heel_r", "toe_r", "sole_r", "heel_l", "toe_l", "sole_l", "toes_r", "hip_mid_r", "torso"]
DEFAULT_CONTACTS = [
    "two_6d=sole_r:6d,sole_l:6d",
    "heel_toe_3d=heel_l:3d,toe_r:3d",
    "mixed=sole_r:6d,toe_l:3d",
]
# Reference placement of a contact = its frame's placement at the state's q, moved by this fixed twist (local
# frame), so that the Baumgarte position term is not zero.
REFERENCE_OFFSET = np.array([0.004, -0.006, 0.003, 0.01, -0.02, 0.015])
# Restitution coefficients: 0 at every state, and RESTITUTION_EXTRA on every fourth state.
RESTITUTION_EXTRA = 0.3
# Tolerance of the in-Python cross-check of the numpy KKT solution against Pinocchio's own solvers.
CROSS_CHECK_RTOL = 1e-8


def flat(x):
    """A numpy array (any shape) as a row-major list of Python floats (repr gives round-trip precision)."""
    return [float(v) for v in np.asarray(x, dtype=float).ravel(order="C")]


def placement(m):
    """An SE3 as {"rotation": row-major 9, "translation": 3}."""
    return {"rotation": flat(m.rotation), "translation": flat(m.translation)}


def parse_contacts(specs):
    """`NAME=FRAME:KIND,...` strings into [(name, [(frame, kind), ...])]."""
    out = []
    for spec in specs:
        if "=" not in spec:
            sys.exit(f"--contacts {spec!r}: expected NAME=FRAME:KIND[,FRAME:KIND...]")
        name, rest = spec.split("=", 1)
        contacts = []
        for item in rest.split(","):
            frame, _, kind = item.partition(":")
            if kind not in ("3d", "6d"):
                sys.exit(f"--contacts {spec!r}: kind of {frame!r} must be 3d or 6d, not {kind!r}")
            contacts.append((frame, kind))
        out.append((name, contacts))
    return out


def frame_id(model, name):
    """Pinocchio's id of the first frame called `name` (the Rust side's `Model::frame_id` also takes the first)."""
    for k, f in enumerate(model.frames):
        if f.name == name:
            return k
    sys.exit(f"model has no frame named {name!r}")


def symmetric_mass_matrix(model, data, q):
    """M(q) from crba with both triangles (Pinocchio fills the upper one only)."""
    m = pin.crba(model, data, q).copy()
    return np.triu(m) + np.triu(m, 1).T


def rel_close(a, b, rtol):
    """|a − b|∞ ≤ rtol · max(1, |b|∞)."""
    a = np.asarray(a)
    b = np.asarray(b)
    return np.max(np.abs(a - b), initial=0.0) <= rtol * max(1.0, np.max(np.abs(b), initial=0.0))


def contact_problem(model, data, q, v, contacts, gains):
    """Stacked LOCAL contact Jacobian J_c, drift γ (Crocoddyl's convention) and the reference placements."""
    kp, kd = gains
    pin.computeJointJacobians(model, data, q)
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.updateFramePlacements(model, data)
    rows, gammas, refs = [], [], []
    offset = pin.exp6(pin.Motion(REFERENCE_OFFSET[:3], REFERENCE_OFFSET[3:]))
    for frame, kind in contacts:
        fid = frame_id(model, frame)
        omf = data.oMf[fid].copy()
        ref = omf * offset
        jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL)
        vel = pin.getFrameVelocity(model, data, fid, pin.LOCAL)
        if kind == "6d":
            acc = pin.getFrameAcceleration(model, data, fid, pin.LOCAL)
            err = pin.log6(ref.actInv(omf))
            gamma = acc.vector + kp * err.vector + kd * vel.vector
            rows.append(jac)
        else:
            acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL)
            err = omf.rotation.T @ (omf.translation - ref.translation)
            gamma = acc.linear + kp * err + kd * vel.linear
            rows.append(jac[:3, :])
        gammas.append(gamma)
        refs.append(ref)
    return np.vstack(rows), np.concatenate(gammas), refs


def kkt_solve(m, j, top, bottom):
    """Solves [M Jᵀ; J 0][x; −λ] = [top; bottom] and returns (x, λ)."""
    nv, nc = m.shape[0], j.shape[0]
    k = np.zeros((nv + nc, nv + nc))
    k[:nv, :nv] = m
    k[:nv, nv:] = j.T
    k[nv:, :nv] = j
    rhs = np.concatenate([top, bottom])
    sol = np.linalg.solve(k, rhs)
    # One step of iterative refinement.
    sol += np.linalg.solve(k, rhs - k @ sol)
    return sol[:nv], -sol[nv:]


def state_record(model, data, q, v, a, tau, frames, contact_sets, gains, index):
    """Everything recorded at one state."""
    nv = model.nv
    rec = {"q": flat(q), "v": flat(v), "a": flat(a), "tau": flat(tau)}

    # Frames: placements, Jacobians, velocity, accelerations.
    pin.computeJointJacobians(model, data, q)
    pin.forwardKinematics(model, data, q, v, a)
    pin.updateFramePlacements(model, data)
    fr = {}
    for name in frames:
        fid = frame_id(model, name)
        fr[name] = {
            "placement": placement(data.oMf[fid]),
            "jacobian_local": flat(pin.getFrameJacobian(model, data, fid, pin.LOCAL)),
            "jacobian_local_world_aligned": flat(pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)),
            "velocity_local": flat(pin.getFrameVelocity(model, data, fid, pin.LOCAL).vector),
            "acceleration_local": flat(pin.getFrameAcceleration(model, data, fid, pin.LOCAL).vector),
            "classical_acceleration_local": flat(pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL).vector),
        }
    rec["frames"] = fr

    # Centre of mass.
    pin.centerOfMass(model, data, q, v)
    rec["com"] = flat(data.com[0])
    rec["vcom"] = flat(data.vcom[0])
    rec["jcom"] = flat(pin.jacobianCenterOfMass(model, data, q))

    # Dynamics.
    rec["rnea"] = flat(pin.rnea(model, data, q, v, a))
    m = symmetric_mass_matrix(model, data, q)
    rec["mass_matrix"] = flat(m)
    b = pin.nonLinearEffects(model, data, q, v).copy()
    rec["nle"] = flat(b)
    rec["gravity"] = flat(pin.computeGeneralizedGravity(model, data, q))
    ddq = pin.aba(model, data, q, v, tau).copy()
    assert rel_close(m @ ddq + b, tau, CROSS_CHECK_RTOL), "aba disagrees with M·ddq + b = tau"
    rec["aba"] = flat(ddq)

    # Contact and impulse dynamics.
    cs = {}
    for name, contacts in contact_sets:
        jc, gamma, refs = contact_problem(model, data, q, v, contacts, gains)
        ddq_c, lam = kkt_solve(m, jc, tau - b, -gamma)
        pdata = model.createData()
        ddq_p = pin.forwardDynamics(model, pdata, q, v, tau, jc, gamma, 0.0).copy()
        lam_p = pdata.lambda_c.copy()
        assert rel_close(ddq_c, ddq_p, CROSS_CHECK_RTOL), f"{name}: numpy KKT ddq != pin.forwardDynamics"
        assert rel_close(lam, lam_p, CROSS_CHECK_RTOL), f"{name}: numpy KKT lambda != pin.forwardDynamics"
        impulses = []
        restitutions = [0.0] + ([RESTITUTION_EXTRA] if index % 4 == 0 else [])
        for e in restitutions:
            v_plus, imp = kkt_solve(m, jc, m @ v, -e * (jc @ v))
            idata = model.createData()
            v_plus_p = pin.impulseDynamics(model, idata, q, v, jc, e, 0.0).copy()
            imp_p = idata.impulse_c.copy()
            assert rel_close(v_plus, v_plus_p, CROSS_CHECK_RTOL), f"{name}: numpy v_plus != pin.impulseDynamics"
            assert rel_close(imp, imp_p, CROSS_CHECK_RTOL), f"{name}: numpy impulse != pin.impulseDynamics"
            impulses.append({"restitution": e, "v_plus": flat(v_plus), "impulse": flat(imp)})
        # The conditioning of J M⁻¹ Jᵀ bounds how well any solver (this one, Pinocchio's, the Rust one) can
        # agree at this state: about cond · 1e-16 relative.
        cond = float(np.linalg.cond(jc @ np.linalg.solve(m, jc.T)))
        if cond > 1e8:
            print(f"warning: state {index}, {name}: cond(J M⁻¹ Jᵀ) = {cond:.1e}", file=sys.stderr)
        cs[name] = {
            "delassus_condition": cond,
            "references": [placement(r) for r in refs],
            "gamma": flat(gamma),
            "ddq": flat(ddq_c),
            "lambda": flat(lam),
            "impulses": impulses,
        }
    rec["contacts"] = cs
    assert len(rec["mass_matrix"]) == nv * nv
    return rec


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("urdf")
    ap.add_argument("out")
    ap.add_argument("--states", type=int, default=24)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--frames", default=",".join(DEFAULT_FRAMES), help="comma-separated frame names")
    ap.add_argument(
        "--contacts",
        action="append",
        help="a contact set NAME=FRAME:KIND[,FRAME:KIND...], KIND 3d or 6d (repeatable; default: the toy's sets)",
    )
    ap.add_argument("--gains", default="100,20", help="Baumgarte gains KP,KD")
    ap.add_argument(
        "--translation-bound",
        type=float,
        default=1.0,
        help="the free-flyer translation is drawn in [-B, B]^3 (default 1)",
    )
    args = ap.parse_args()

    frames = [f for f in args.frames.split(",") if f]
    contact_sets = parse_contacts(args.contacts or DEFAULT_CONTACTS)
    gains = [float(x) for x in args.gains.split(",")]
    if len(gains) != 2:
        sys.exit("--gains: expected KP,KD")

    model = pin.buildModelFromUrdf(args.urdf, pin.JointModelFreeFlyer())
    data = model.createData()
    for name in frames:
        frame_id(model, name)
    for _, contacts in contact_sets:
        for f, _ in contacts:
            frame_id(model, f)

    # Finite bounds for the free-flyer translation; the joints keep their URDF limits.
    lower = model.lowerPositionLimit.copy()
    upper = model.upperPositionLimit.copy()
    lower[:3] = -args.translation_bound
    upper[:3] = args.translation_bound
    model.lowerPositionLimit = lower
    model.upperPositionLimit = upper

    pin.seed(args.seed)
    rng = np.random.default_rng(args.seed)
    states = []
    for k in range(args.states):
        q = pin.randomConfiguration(model)
        v = rng.standard_normal(model.nv)
        a = rng.standard_normal(model.nv)
        tau = rng.standard_normal(model.nv)
        states.append(state_record(model, data, q, v, a, tau, frames, contact_sets, gains, k))

    out_dir = os.path.dirname(os.path.abspath(args.out))
    doc = {
        "format": 1,
        "generator": "tools/pinocchio_golden.py",
        "pinocchio_version": pin.__version__,
        "numpy_version": np.__version__,
        "urdf": os.path.relpath(os.path.abspath(args.urdf), out_dir),
        "seed": args.seed,
        "translation_bound": args.translation_bound,
        "model": {
            "nq": model.nq,
            "nv": model.nv,
            "njoints": model.njoints,
            "joint_names": list(model.names),
            "frame_names": [f.name for f in model.frames],
            "total_mass": float(sum(i.mass for i in model.inertias)),
            "gravity": flat(model.gravity.vector),
        },
        "frames": frames,
        "gains": gains,
        "reference_offset": flat(REFERENCE_OFFSET),
        "contact_sets": [
            {"name": n, "contacts": [{"frame": f, "kind": k} for f, k in cs]} for n, cs in contact_sets
        ],
        "states": states,
    }
    with open(args.out, "w") as fh:
        json.dump(doc, fh, separators=(",", ":"))
        fh.write("\n")
    size = os.path.getsize(args.out)
    print(f"{args.out}: {len(states)} states, nq={model.nq}, nv={model.nv}, {size / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
