#!/usr/bin/env python3
"""Golden values of rigid-body dynamics and their derivatives from Pinocchio, for `optimizer/tests/golden.rs`.

Usage:
    python3 tools/pinocchio_golden.py URDF OUT.json [--states 24] [--first-state 0] [--seed 1]
        [--frames heel_r,toe_r,...] [--contacts NAME=FRAME:KIND[,FRAME:KIND...]]... [--gains KP,KD]
        [--translation-bound 1] [--derivative-states N] [--derivative-frames a,b,...]

The model is built exactly as the Rust side builds it: `pin.buildModelFromUrdf(URDF, pin.JointModelFreeFlyer())`.
States are drawn from a seeded sequence (q from `pin.randomConfiguration` with the free-flyer translation bounded
to [-B, B]^3, B = 1 unless --translation-bound, and the joints within their URDF limits; v, a, tau standard normal
from a numpy generator); the file holds states K .. K+N-1 of that sequence (K = --first-state, N = --states), so
that one sequence can be split over several files. Each state records, with full double precision:

- placements oMf, LOCAL and LOCAL_WORLD_ALIGNED Jacobians, LOCAL velocity, LOCAL spatial and classical
  acceleration (with the state's a) of the listed frames;
- the centre of mass, its velocity and Jacobian; rnea(q, v, a); M (crba, symmetrized); nle; g; aba(q, v, tau);
- for each named contact set (with the condition number of J M⁻¹ Jᵀ, which bounds the attainable agreement),
  Crocoddyl-convention contact dynamics (LOCAL frames, Baumgarte gains) solved as a
  KKT system in numpy, and impulse dynamics (restitution 0, and 0.3 on every fourth state); both are cross-checked
  against `pin.forwardDynamics` / `pin.impulseDynamics` (the script fails if they disagree);
- on the first --derivative-states states of the file (default: all), a "derivatives" record:
  `computeRNEADerivatives` (without and with one random external force per joint, joint frames),
  `computeABADerivatives` (M⁻¹ symmetrized), `dIntegrate` / `dDifference` (ARG0, ARG1), the LOCAL and
  LOCAL_WORLD_ALIGNED frame velocity derivatives and the LOCAL frame acceleration derivatives of the
  --derivative-frames, and per contact set the derivatives of the contact dynamics ∂(ddq, λ)/∂(q, v, τ) and of
  the impulse dynamics ∂(v⁺, Λ)/∂(q, v⁻), assembled from Pinocchio's pieces in the KKT formulation Crocoddyl
  uses.
  Every derivative is checked in the script against central finite differences (the contact and impulse ones
  against finite differences of the script's own numpy KKT solve; the impulse ones also against
  `pin.computeImpulseDynamicsDerivatives`, the KKT inverse against `pin.getKKTContactDynamicMatrixInverse`).

Matrices of the base quantities are stored row-major and flattened; a placement is {"rotation": 9 row-major,
"translation": 3}; motions and forces are [linear; angular]; q keeps Pinocchio's layout (base quaternion x, y, z,
w). A derivative matrix is {"rows": R, "cols": C} with either "data" (row-major list of numbers) or "f64le" (the
row-major float64 values, little-endian, base64): whichever is shorter (text for mostly-zero matrices).
"""

import argparse
import base64
import json
import os
import sys
import time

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
# Finite-difference checks of the derivatives: central differences with the first of these (step, order) that
# agrees, to this relative tolerance.
FD_STEPS = ((1e-6, 2), (1e-5, 2), (1e-4, 2), (1e-3, 4), (1e-2, 4))
FD_RTOL = 1e-6
FD_GOOD = 1e-2
# Scale of the random external forces of the RNEA derivatives (per joint, joint frame): N and N·m.
FEXT_SCALE = (10.0, 2.0)
# Scale of the random tangent vectors of dIntegrate / dDifference.
TANGENT_SCALE = 0.5

# Worst finite-difference error seen per checked quantity (relative), reported at the end.
FD_WORST = {}


def flat(x):
    """A numpy array (any shape) as a row-major list of Python floats (repr gives round-trip precision)."""
    return [float(v) for v in np.asarray(x, dtype=float).ravel(order="C")]


def matrix(x):
    """A 2-D array as {"rows", "cols", "data" | "f64le"}, whichever encoding is shorter."""
    x = np.asarray(x, dtype=float)
    assert x.ndim == 2, x.shape
    rows, cols = x.shape
    text = flat(x)
    b64 = base64.b64encode(np.ascontiguousarray(x, dtype="<f8").tobytes(order="C")).decode("ascii")
    out = {"rows": rows, "cols": cols}
    if len(json.dumps(text, separators=(",", ":"))) <= len(b64) + 2:
        out["data"] = text
    else:
        out["f64le"] = b64
    return out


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


def symmetrize_upper(m):
    """A symmetric matrix from its upper triangle."""
    return np.triu(m) + np.triu(m, 1).T


def rel_err(a, b):
    """|a − b|∞ / max(1, |b|∞)."""
    a = np.asarray(a)
    b = np.asarray(b)
    return np.max(np.abs(a - b), initial=0.0) / max(1.0, np.max(np.abs(b), initial=0.0))


def rel_close(a, b, rtol):
    """|a − b|∞ ≤ rtol · max(1, |b|∞)."""
    return rel_err(a, b) <= rtol


def skew(x):
    """[x]ₓ."""
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


# ---------------------------------------------------------------------------------------------------------------
# Finite differences
# ---------------------------------------------------------------------------------------------------------------


def central(g, h, order):
    """Central difference of the scalar-parameter function g at 0: 3-point (order 2) or 5-point (order 4)."""
    if order == 2:
        return (np.asarray(g(h)) - np.asarray(g(-h))) / (2 * h)
    return (-np.asarray(g(2 * h)) + 8 * np.asarray(g(h)) - 8 * np.asarray(g(-h)) + np.asarray(g(-2 * h))) / (12 * h)


def fd_q(model, f, q, h, order=2):
    """Central differences of `f` (to a flat array) along the tangent space of q: column k ≈ ∂f/∂(q ⊕ δ_k)."""
    nv = model.nv
    cols = []
    for k in range(nv):
        e = np.zeros(nv)
        e[k] = 1.0
        cols.append(central(lambda t: f(pin.integrate(model, q, t * e)), h, order))
    return np.array(cols).T


def fd_vec(f, x, h, order=2):
    """Central differences of `f` with respect to the vector x."""
    cols = []
    for k in range(len(x)):
        e = np.zeros(len(x))
        e[k] = 1.0
        cols.append(central(lambda t: f(x + t * e), h, order))
    return np.array(cols).T


def on_q(model, f, q):
    """The finite differences of `f` along the tangent space of q, as a function of (step, order) for fd_check."""
    return lambda h, order: fd_q(model, f, q, h, order)


def on_vec(f, x):
    """The finite differences of `f` with respect to x, as a function of (step, order) for fd_check."""
    return lambda h, order: fd_vec(f, x, h, order)


def fd_check(name, analytic, numeric, where, rtol=FD_RTOL):
    """Stops the script unless `analytic` matches `numeric`: an array (another implementation), or a function of
    (step, order) giving central finite differences. These are tried with each (step, order) of FD_STEPS in turn
    until one agrees to FD_GOOD · rtol, and the best one counts: the truncation error grows with the step, the
    round-off error as 1/step, and the best step depends on the scale of the function against that of its
    derivative (a contact state with accelerations of 3.6e4 and ∂ddq/∂v of 5.7e2 needs the 5-point stencil at 1e-2).
    A wrong derivative agrees at none."""
    if callable(numeric):
        best = None
        for h, order in FD_STEPS:
            err = rel_err(numeric(h, order), analytic)
            if best is None or err < best[0]:
                best = (err, h, order)
            if err <= FD_GOOD * rtol:
                break
        err, h, order = best
        label = f"{where}, h = {h:g}" + ("" if order == 2 else " (5-point)")
    else:
        err = rel_err(numeric, analytic)
        label = where
    w = FD_WORST.get(name)
    if w is None or err > w[0]:
        FD_WORST[name] = (err, label)
    if not err <= rtol:
        kind = "central finite differences" if callable(numeric) else "the reference"
        sys.exit(f"{label}: {name} disagrees with {kind}: relative error {err:.3e} > {rtol:g}")


# ---------------------------------------------------------------------------------------------------------------
# Contact and impulse dynamics (numpy KKT)
# ---------------------------------------------------------------------------------------------------------------


def reference_placements(model, data, q, contacts):
    """The reference placement of each contact: its frame's placement at q moved by REFERENCE_OFFSET."""
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    offset = pin.exp6(pin.Motion(REFERENCE_OFFSET[:3], REFERENCE_OFFSET[3:]))
    return [data.oMf[frame_id(model, frame)] * offset for frame, _ in contacts]


def contact_problem(model, data, q, v, contacts, gains, refs):
    """Stacked LOCAL contact Jacobian J_c and drift γ (Crocoddyl's convention) for the given reference placements."""
    kp, kd = gains
    pin.computeJointJacobians(model, data, q)
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.updateFramePlacements(model, data)
    rows, gammas = [], []
    for (frame, kind), ref in zip(contacts, refs):
        fid = frame_id(model, frame)
        omf = data.oMf[fid]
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
    return np.vstack(rows), np.concatenate(gammas)


def kkt_matrix(m, j):
    """[M Jᵀ; J 0]."""
    nv, nc = m.shape[0], j.shape[0]
    k = np.zeros((nv + nc, nv + nc))
    k[:nv, :nv] = m
    k[:nv, nv:] = j.T
    k[nv:, :nv] = j
    return k


def refined_solve(k, rhs):
    """np.linalg.solve with one step of iterative refinement (rhs a vector or a matrix)."""
    sol = np.linalg.solve(k, rhs)
    sol += np.linalg.solve(k, rhs - k @ sol)
    return sol


def kkt_solve(m, j, top, bottom):
    """Solves [M Jᵀ; J 0][x; −λ] = [top; bottom] and returns (x, λ); top and bottom may be matrices (columns)."""
    nv = m.shape[0]
    sol = refined_solve(kkt_matrix(m, j), np.concatenate([top, bottom]))
    return sol[:nv], -sol[nv:]


def contact_forward(model, data, q, v, tau, contacts, gains, refs):
    """(ddq, λ) of the contact dynamics by the numpy KKT solve."""
    jc, gamma = contact_problem(model, data, q, v, contacts, gains, refs)
    m = symmetric_mass_matrix(model, data, q)
    b = pin.nonLinearEffects(model, data, q, v)
    return kkt_solve(m, jc, tau - b, -gamma)


def impulse_forward(model, data, q, v_minus, contacts, e):
    """(v⁺, Λ) of the impulse dynamics by the numpy KKT solve."""
    refs = reference_placements(model, data, q, contacts)
    jc, _ = contact_problem(model, data, q, v_minus, contacts, (0.0, 0.0), refs)
    m = symmetric_mass_matrix(model, data, q)
    return kkt_solve(m, jc, m @ v_minus, -e * (jc @ v_minus))


def forces_on_joints(model, contacts, lam):
    """The contact forces λ (contact frames) as one external force per joint (joint frames), a pin.StdVec_Force."""
    fext = pin.StdVec_Force()
    for _ in range(model.njoints):
        fext.append(pin.Force.Zero())
    off = 0
    for frame, kind in contacts:
        f = model.frames[frame_id(model, frame)]
        if kind == "6d":
            local = pin.Force(lam[off : off + 3], lam[off + 3 : off + 6])
            off += 6
        else:
            local = pin.Force(lam[off : off + 3], np.zeros(3))
            off += 3
        fext[f.parentJoint] = fext[f.parentJoint] + f.placement.act(local)
    return fext


def constraint_models(model, contacts, refs=None, gains=(0.0, 0.0)):
    """Pinocchio's rigid constraint models of a contact set: LOCAL, the world (joint 0) as the second body at the
    reference placements, Baumgarte gains. This is Crocoddyl's convention: Pinocchio's 6D error is
    log6(ref⁻¹·oMf) and its 3D drift the classical acceleration."""
    out = []
    for k, (frame, kind) in enumerate(contacts):
        f = model.frames[frame_id(model, frame)]
        t = pin.ContactType.CONTACT_6D if kind == "6d" else pin.ContactType.CONTACT_3D
        ref = pin.SE3.Identity() if refs is None else refs[k]
        c = pin.RigidConstraintModel(t, model, f.parentJoint, f.placement, 0, ref, pin.LOCAL)
        c.m_baumgarte_parameters.Kp = gains[0]
        c.m_baumgarte_parameters.Kd = gains[1]
        out.append(c)
    return out


def contact_dynamics_derivatives(model, data, q, v, contacts, gains, refs, m, jc, ddq, lam):
    """∂(ddq, λ)/∂(q, v, τ) of the contact dynamics at its solution (ddq, λ), in Crocoddyl's KKT formulation.

    Differentiating M a + b − Jᵀλ = τ and J a + γ = 0 gives
    [M Jᵀ; J 0][∂a; −∂λ] = [∂τ − ∂R; −∂c], with R = rnea(q, v, a, fext = λ) and c = J a + γ at fixed
    (a, λ).
    ∂R from computeRNEADerivatives; ∂c per contact from getFrameAccelerationDerivatives (LOCAL) after
    computeForwardKinematicsDerivatives(q, v, a), the Baumgarte terms (6D: Kp·Jlog6(ref⁻¹·oMf)·J + Kd·∂v;
    3D: Kp·(J_lin + [e]ₓ J_ang) + Kd·∂v_lin) and for 3D the classical term ω×v_lin by the product rule.
    """
    kp, kd = gains
    nv = model.nv
    fext = forces_on_joints(model, contacts, lam)
    tau_check = pin.rnea(model, data, q, v, ddq, fext).copy()
    dr_dq, dr_dv, _ = (x.copy() for x in pin.computeRNEADerivatives(model, data, q, v, ddq, fext))
    pin.computeForwardKinematicsDerivatives(model, data, q, v, ddq)
    pin.updateFramePlacements(model, data)
    dc_dq, dc_dv = [], []
    for (frame, kind), ref in zip(contacts, refs):
        fid = frame_id(model, frame)
        v_dq, a_dq, a_dv, a_da = (x.copy() for x in pin.getFrameAccelerationDerivatives(model, data, fid, pin.LOCAL))
        jac = a_da
        omf = data.oMf[fid]
        if kind == "6d":
            jl = pin.Jlog6(ref.actInv(omf))
            dc_dq.append(a_dq + kp * jl @ jac + kd * v_dq)
            dc_dv.append(a_dv + kd * jac)
        else:
            vel = pin.getFrameVelocity(model, data, fid, pin.LOCAL)
            sw, sv = skew(vel.angular), skew(vel.linear)
            e = omf.rotation.T @ (omf.translation - ref.translation)
            dc_dq.append(
                a_dq[:3] + sw @ v_dq[:3] - sv @ v_dq[3:] + kp * (jac[:3] + skew(e) @ jac[3:]) + kd * v_dq[:3]
            )
            dc_dv.append(a_dv[:3] + sw @ jac[:3] - sv @ jac[3:] + kd * jac[:3])
    dc_dq, dc_dv = np.vstack(dc_dq), np.vstack(dc_dv)
    nc = jc.shape[0]
    da_dq, dl_dq = kkt_solve(m, jc, -dr_dq, -dc_dq)
    da_dv, dl_dv = kkt_solve(m, jc, -dr_dv, -dc_dv)
    da_dtau, dl_dtau = kkt_solve(m, jc, np.eye(nv), np.zeros((nc, nv)))
    return {
        "tau_check": tau_check,
        "da_dq": da_dq,
        "da_dv": da_dv,
        "da_dtau": da_dtau,
        "dl_dq": dl_dq,
        "dl_dv": dl_dv,
        "dl_dtau": dl_dtau,
    }


def impulse_dynamics_derivatives(model, model0, data, data0, q, v_minus, contacts, e, m, jc, v_plus, imp):
    """∂(v⁺, Λ)/∂(q, v⁻) of the impulse dynamics at its solution.

    Differentiating M(q)(v⁺ − v⁻) − J(q)ᵀΛ = 0 and J(q)(v⁺ + e v⁻) = 0: ∂/∂q of the first at fixed (v⁺, Λ) is
    the RNEA q-derivative at zero velocity, acceleration v⁺ − v⁻, no gravity and fext = Λ (model0 has zero
    gravity); of the second, the LOCAL frame velocity q-derivatives at velocity v⁺ + e v⁻. For v⁻:
    [M Jᵀ; J 0][∂v⁺; −∂Λ] = [M; −e J].
    """
    nv = model.nv
    fext = forces_on_joints(model, contacts, imp)
    dr_dq = pin.computeRNEADerivatives(model0, data0, q, np.zeros(nv), v_plus - v_minus, fext)[0].copy()
    pin.computeForwardKinematicsDerivatives(model, data, q, v_plus + e * v_minus, np.zeros(nv))
    dc_dq = []
    for frame, kind in contacts:
        fid = frame_id(model, frame)
        v_dq = pin.getFrameVelocityDerivatives(model, data, fid, pin.LOCAL)[0].copy()
        dc_dq.append(v_dq if kind == "6d" else v_dq[:3])
    dc_dq = np.vstack(dc_dq)
    dv_dq, dl_dq = kkt_solve(m, jc, -dr_dq, -dc_dq)
    dv_dv, dl_dv = kkt_solve(m, jc, m, -e * jc)
    return {"dv_dq": dv_dq, "dv_dv": dv_dv, "dl_dq": dl_dq, "dl_dv": dl_dv}


# ---------------------------------------------------------------------------------------------------------------
# Records
# ---------------------------------------------------------------------------------------------------------------


def state_record(model, data, q, v, a, tau, frames, contact_sets, gains, index):
    """Everything recorded at one state, except the derivatives."""
    nv = model.nv
    rec = {"index": index, "q": flat(q), "v": flat(v), "a": flat(a), "tau": flat(tau)}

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
        refs = reference_placements(model, data, q, contacts)
        jc, gamma = contact_problem(model, data, q, v, contacts, gains, refs)
        ddq_c, lam = kkt_solve(m, jc, tau - b, -gamma)
        pdata = model.createData()
        ddq_p = pin.forwardDynamics(model, pdata, q, v, tau, jc, gamma, 0.0).copy()
        lam_p = pdata.lambda_c.copy()
        assert rel_close(ddq_c, ddq_p, CROSS_CHECK_RTOL), f"{name}: numpy KKT ddq != pin.forwardDynamics"
        assert rel_close(lam, lam_p, CROSS_CHECK_RTOL), f"{name}: numpy KKT lambda != pin.forwardDynamics"
        impulses = []
        for e in restitutions(index):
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


def restitutions(index):
    """The restitution coefficients of the impulses at state `index`."""
    return [0.0] + ([RESTITUTION_EXTRA] if index % 4 == 0 else [])


def derivative_record(model, model0, data, data0, q, v, a, tau, deriv_frames, contact_sets, gains, seed, index):
    """The derivatives at one state, each checked against central finite differences."""
    nv = model.nv
    at = f"state {index}"
    # Randomness of the derivative records only: it does not shift the state sequence.
    rng = np.random.default_rng([seed, index, 7])
    rec = {}

    # RNEA derivatives, without and with one random external force per joint (joint frames).
    dtau_dq, dtau_dv, dtau_da = (x.copy() for x in pin.computeRNEADerivatives(model, data, q, v, a))
    m = symmetric_mass_matrix(model, data, q)
    assert rel_close(symmetrize_upper(dtau_da), m, CROSS_CHECK_RTOL), "computeRNEADerivatives: dtau_da != M"
    fd_check("rnea.dtau_dq", dtau_dq, on_q(model, lambda x: pin.rnea(model, data, x, v, a), q), at)
    fd_check("rnea.dtau_dv", dtau_dv, on_vec(lambda x: pin.rnea(model, data, q, x, a), v), at)
    forces = np.zeros((model.njoints, 6))
    fext = pin.StdVec_Force()
    fext.append(pin.Force.Zero())
    for j in range(1, model.njoints):
        forces[j, :3] = FEXT_SCALE[0] * rng.standard_normal(3)
        forces[j, 3:] = FEXT_SCALE[1] * rng.standard_normal(3)
        fext.append(pin.Force(forces[j, :3], forces[j, 3:]))
    tau_fext = pin.rnea(model, data, q, v, a, fext).copy()
    dtau_dq_f, dtau_dv_f, _ = (x.copy() for x in pin.computeRNEADerivatives(model, data, q, v, a, fext))
    fd_check("rnea.dtau_dq (fext)", dtau_dq_f, on_q(model, lambda x: pin.rnea(model, data, x, v, a, fext), q), at)
    # External forces in joint frames do not depend on v: ∂τ/∂v is the same with and without them.
    assert rel_close(dtau_dv_f, dtau_dv, 1e-12), "computeRNEADerivatives: dtau_dv depends on fext"
    rec["rnea"] = {
        "dtau_dq": matrix(dtau_dq),
        "dtau_dv": matrix(dtau_dv),
        "fext": flat(forces),
        "tau_fext": flat(tau_fext),
        "dtau_dq_fext": matrix(dtau_dq_f),
    }

    # ABA derivatives (Pinocchio fills the upper triangle of M⁻¹ only).
    ddq_dq, ddq_dv, minv = (x.copy() for x in pin.computeABADerivatives(model, data, q, v, tau))
    minv = symmetrize_upper(minv)
    assert rel_close(minv @ m, np.eye(nv), 1e-9), "computeABADerivatives: Minv·M != I"
    fd_check("aba.ddq_dq", ddq_dq, on_q(model, lambda x: pin.aba(model, data, x, v, tau), q), at)
    fd_check("aba.ddq_dv", ddq_dv, on_vec(lambda x: pin.aba(model, data, q, x, tau), v), at)
    rec["aba"] = {"ddq_dq": matrix(ddq_dq), "ddq_dv": matrix(ddq_dv), "minv": matrix(minv)}

    # Configuration space: dIntegrate at (q, dv), dDifference at (q, q ⊕ dq).
    dv = TANGENT_SCALE * rng.standard_normal(nv)
    q1 = pin.integrate(model, q, TANGENT_SCALE * rng.standard_normal(nv))
    ji0 = pin.dIntegrate(model, q, dv, pin.ArgumentPosition.ARG0).copy()
    ji1 = pin.dIntegrate(model, q, dv, pin.ArgumentPosition.ARG1).copy()
    jd0 = pin.dDifference(model, q, q1, pin.ArgumentPosition.ARG0).copy()
    jd1 = pin.dDifference(model, q, q1, pin.ArgumentPosition.ARG1).copy()
    qi = pin.integrate(model, q, dv)
    d0 = pin.difference(model, q, q1)

    def around(base, f):
        """The tangent at `base` of a configuration-valued map, for finite differences."""
        return lambda x: pin.difference(model, base, f(x))

    fd_check("integrate.d_dq", ji0, on_q(model, around(qi, lambda x: pin.integrate(model, x, dv)), q), at)
    fd_check("integrate.d_dv", ji1, on_vec(around(qi, lambda x: pin.integrate(model, q, x)), dv), at)
    fd_check("difference.d_dq0", jd0, on_q(model, lambda x: pin.difference(model, x, q1) - d0, q), at)
    fd_check("difference.d_dq1", jd1, on_q(model, lambda x: pin.difference(model, q, x) - d0, q1), at)
    rec["configuration"] = {
        "dv": flat(dv),
        "q1": flat(q1),
        "integrate_dq": matrix(ji0),
        "integrate_dv": matrix(ji1),
        "difference_dq0": matrix(jd0),
        "difference_dq1": matrix(jd1),
    }

    # Frame velocity (LOCAL, LOCAL_WORLD_ALIGNED) and acceleration (LOCAL) derivatives.
    pin.computeForwardKinematicsDerivatives(model, data, q, v, a)
    fr = {}
    for name in deriv_frames:
        fid = frame_id(model, name)
        lv_dq, lv_dv = (x.copy() for x in pin.getFrameVelocityDerivatives(model, data, fid, pin.LOCAL))
        wv_dq, wv_dv = (x.copy() for x in pin.getFrameVelocityDerivatives(model, data, fid, pin.LOCAL_WORLD_ALIGNED))
        # Pinocchio 4.1's LOCAL_WORLD_ALIGNED ∂v/∂q is that of the world spatial velocity taken at the frame's
        # current (fixed) origin; the partial derivative of getFrameVelocity(LOCAL_WORLD_ALIGNED) at fixed v, which
        # the Rust side computes and the finite differences below check, adds ω × ∂p/∂q = [ω]ₓ J_lin.
        omega = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).angular
        wv_dq[:3] += skew(omega) @ wv_dv[:3]
        acc_derivatives = pin.getFrameAccelerationDerivatives(model, data, fid, pin.LOCAL)
        av_dq, aa_dq, aa_dv, aa_da = (x.copy() for x in acc_derivatives)
        assert rel_close(av_dq, lv_dq, 1e-12) and rel_close(aa_da, lv_dv, 1e-12)
        fr[name] = {
            "velocity_local_dq": matrix(lv_dq),
            "velocity_local_dv": matrix(lv_dv),
            "velocity_lwa_dq": matrix(wv_dq),
            "velocity_lwa_dv": matrix(wv_dv),
            "acceleration_local_dq": matrix(aa_dq),
            "acceleration_local_dv": matrix(aa_dv),
        }
        fd_data = model.createData()

        def frame_motion(x_q, x_v, x_a, rf, acc):
            pin.forwardKinematics(model, fd_data, x_q, x_v, x_a)
            pin.updateFramePlacements(model, fd_data)
            if acc:
                return pin.getFrameAcceleration(model, fd_data, fid, rf).vector.copy()
            return pin.getFrameVelocity(model, fd_data, fid, rf).vector.copy()

        for label, rf, dq_, dv_ in (("local", pin.LOCAL, lv_dq, lv_dv), ("lwa", pin.LOCAL_WORLD_ALIGNED, wv_dq, wv_dv)):
            fd_check(f"frame.velocity_{label}_dq", dq_, on_q(model, lambda x: frame_motion(x, v, a, rf, False), q), at)
            fd_check(f"frame.velocity_{label}_dv", dv_, on_vec(lambda x: frame_motion(q, x, a, rf, False), v), at)
        fd_check(
            "frame.acceleration_local_dq", aa_dq, on_q(model, lambda x: frame_motion(x, v, a, pin.LOCAL, True), q), at
        )
        fd_check("frame.acceleration_local_dv", aa_dv, on_vec(lambda x: frame_motion(q, x, a, pin.LOCAL, True), v), at)
        # frame_motion moved fd_data only; the derivative data is untouched.
    rec["frames"] = fr

    # Contact and impulse dynamics derivatives.
    b = pin.nonLinearEffects(model, data, q, v).copy()
    fd_data = model.createData()
    cs = {}
    for name, contacts in contact_sets:
        where = f"{at}, {name}"
        refs = reference_placements(model, data, q, contacts)
        jc, gamma = contact_problem(model, data, q, v, contacts, gains, refs)
        ddq, lam = kkt_solve(m, jc, tau - b, -gamma)
        d = contact_dynamics_derivatives(model, data, q, v, contacts, gains, refs, m, jc, ddq, lam)
        assert rel_close(d["tau_check"], tau, CROSS_CHECK_RTOL), f"{where}: rnea(q, v, ddq, fext = λ) != τ"
        # The KKT inverse against Pinocchio's.
        pdata = model.createData()
        pin.forwardDynamics(model, pdata, q, v, tau, jc, gamma, 0.0)
        kinv_p = pin.getKKTContactDynamicMatrixInverse(model, pdata, jc).copy()
        kinv = refined_solve(kkt_matrix(m, jc), np.eye(nv + jc.shape[0]))
        fd_check("contact KKT inverse vs pin.getKKTContactDynamicMatrixInverse", kinv, kinv_p, where, 1e-8)

        def sol(x_q, x_v, x_tau):
            return np.concatenate(contact_forward(model, fd_data, x_q, x_v, x_tau, contacts, gains, refs))

        def nd_q(h, order):
            return fd_q(model, lambda x: sol(x, v, tau), q, h, order)

        def nd_v(h, order):
            return fd_vec(lambda x: sol(q, x, tau), v, h, order)

        # Linear in τ: a unit step has no truncation error.
        nd_t = fd_vec(lambda x: sol(q, v, x), tau, 1.0)
        fd_check("contact.d(ddq, λ)/dq", np.vstack([d["da_dq"], d["dl_dq"]]), nd_q, where)
        fd_check("contact.d(ddq, λ)/dv", np.vstack([d["da_dv"], d["dl_dv"]]), nd_v, where)
        fd_check("contact.d(ddq, λ)/dτ (h = 1)", np.vstack([d["da_dtau"], d["dl_dtau"]]), nd_t, where)
        # Pinocchio's own constraint dynamics and derivatives with the same references and Baumgarte gains.
        cmodels = constraint_models(model, contacts, refs, gains)
        cdatas = [c.createData() for c in cmodels]
        prox = pin.ProximalSettings(1e-14, 1e-14, 0.0, 1)
        cdata = model.createData()
        pin.initConstraintDynamics(model, cdata, cmodels, cdatas)
        ddq_p = pin.constraintDynamics(model, cdata, q, v, tau, cmodels, cdatas, prox).copy()
        fd_check("contact ddq vs pin.constraintDynamics", ddq, ddq_p, where, 1e-8)
        fd_check("contact λ vs pin.constraintDynamics", lam, cdata.lambda_c, where, 1e-8)
        pin.computeConstraintDynamicsDerivatives(model, cdata, cmodels, cdatas, prox)
        for k, pk in (
            ("da_dq", "ddq_dq"),
            ("da_dv", "ddq_dv"),
            ("da_dtau", "ddq_dtau"),
            ("dl_dq", "dlambda_dq"),
            ("dl_dv", "dlambda_dv"),
            ("dl_dtau", "dlambda_dtau"),
        ):
            fd_check(f"contact.{k} vs pin.computeConstraintDynamicsDerivatives", d[k], getattr(cdata, pk), where, 1e-8)
        rec_c = {k: matrix(d[k]) for k in ("da_dq", "da_dv", "da_dtau", "dl_dq", "dl_dv", "dl_dtau")}

        impulses = []
        cmodels = constraint_models(model, contacts)
        for e in restitutions(index):
            w = f"{where}, e = {e}"
            v_plus, imp = kkt_solve(m, jc, m @ v, -e * (jc @ v))
            di = impulse_dynamics_derivatives(model, model0, data, data0, q, v, contacts, e, m, jc, v_plus, imp)

            def isol(x_q, x_v):
                return np.concatenate(impulse_forward(model, fd_data, x_q, x_v, contacts, e))

            dq_all = np.vstack([di["dv_dq"], di["dl_dq"]])
            dv_all = np.vstack([di["dv_dv"], di["dl_dv"]])
            fd_check("impulse.d(v⁺, Λ)/dq", dq_all, on_q(model, lambda x: isol(x, v), q), w)
            fd_check("impulse.d(v⁺, Λ)/dv⁻", dv_all, on_vec(lambda x: isol(q, x), v), w)
            # Pinocchio's own impulse derivatives (constraint-model API; its ∂v⁺/∂v⁻ leaves out the identity).
            idata = model.createData()
            cdatas = [c.createData() for c in cmodels]
            prox = pin.ProximalSettings(1e-14, 1e-14, 0.0, 1)
            pin.initConstraintDynamics(model, idata, cmodels, cdatas)
            vp_p = pin.impulseDynamics(model, idata, q, v, cmodels, cdatas, e, prox).copy()
            fd_check("impulse v⁺ vs pin.impulseDynamics (constraint models)", v_plus, vp_p, w, 1e-8)
            pin.computeImpulseDynamicsDerivatives(model, idata, cmodels, cdatas, e, prox)
            fd_check("impulse.dv_dq vs pin.computeImpulseDynamicsDerivatives", di["dv_dq"], idata.ddq_dq, w, 1e-8)
            fd_check(
                "impulse.dv_dv vs pin.computeImpulseDynamicsDerivatives",
                di["dv_dv"],
                idata.ddq_dv + np.eye(nv),
                w,
                1e-8,
            )
            fd_check("impulse.dl_dq vs pin.computeImpulseDynamicsDerivatives", di["dl_dq"], idata.dlambda_dq, w, 1e-8)
            fd_check("impulse.dl_dv vs pin.computeImpulseDynamicsDerivatives", di["dl_dv"], idata.dlambda_dv, w, 1e-8)
            impulses.append({"restitution": e, **{k: matrix(di[k]) for k in ("dv_dq", "dv_dv", "dl_dq", "dl_dv")}})
        rec_c["impulses"] = impulses
        cs[name] = rec_c
    rec["contacts"] = cs
    return rec


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("urdf")
    ap.add_argument("out")
    ap.add_argument("--states", type=int, default=24, help="number of states in the file")
    ap.add_argument(
        "--first-state", type=int, default=0, help="index of the file's first state in the seeded sequence"
    )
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
    ap.add_argument(
        "--derivative-states",
        type=int,
        default=None,
        help="record the derivatives on the first N states of the file (default: all)",
    )
    ap.add_argument(
        "--derivative-frames",
        default=None,
        help="comma-separated frames whose velocity/acceleration derivatives are recorded (default: --frames)",
    )
    args = ap.parse_args()

    frames = [f for f in args.frames.split(",") if f]
    deriv_frames = frames if args.derivative_frames is None else [f for f in args.derivative_frames.split(",") if f]
    contact_sets = parse_contacts(args.contacts or DEFAULT_CONTACTS)
    gains = [float(x) for x in args.gains.split(",")]
    if len(gains) != 2:
        sys.exit("--gains: expected KP,KD")
    n_deriv = args.states if args.derivative_states is None else min(args.derivative_states, args.states)

    model = pin.buildModelFromUrdf(args.urdf, pin.JointModelFreeFlyer())
    data = model.createData()
    for name in frames + deriv_frames:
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
    # The same model without gravity (impulse dynamics derivatives).
    model0 = pin.Model(model)
    model0.gravity = pin.Motion.Zero()
    data0 = model0.createData()

    pin.seed(args.seed)
    rng = np.random.default_rng(args.seed)
    states = []
    t0 = time.time()
    for k in range(args.first_state + args.states):
        q = pin.randomConfiguration(model)
        v = rng.standard_normal(model.nv)
        a = rng.standard_normal(model.nv)
        tau = rng.standard_normal(model.nv)
        if k < args.first_state:
            continue
        rec = state_record(model, data, q, v, a, tau, frames, contact_sets, gains, k)
        if len(states) < n_deriv:
            rec["derivatives"] = derivative_record(
                model, model0, data, data0, q, v, a, tau, deriv_frames, contact_sets, gains, args.seed, k
            )
        states.append(rec)

    out_dir = os.path.dirname(os.path.abspath(args.out))
    doc = {
        "format": 2,
        "generator": "tools/pinocchio_golden.py",
        "pinocchio_version": pin.__version__,
        "numpy_version": np.__version__,
        "urdf": os.path.relpath(os.path.abspath(args.urdf), out_dir),
        "seed": args.seed,
        "first_state": args.first_state,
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
        "derivative_frames": deriv_frames,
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
    print(
        f"{args.out}: states {args.first_state}..{args.first_state + len(states) - 1} "
        f"({n_deriv} with derivatives), nq={model.nq}, nv={model.nv}, {size / 1e6:.2f} MB, {time.time() - t0:.0f} s"
    )
    if FD_WORST:
        print("worst relative error of the derivatives against finite differences / Pinocchio:")
        for name, (err, where) in FD_WORST.items():
            print(f"  {name:<64} {err:.2e}  ({where})")


if __name__ == "__main__":
    main()
