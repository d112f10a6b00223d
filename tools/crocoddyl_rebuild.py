#!/usr/bin/env python3
"""Rebuild a `gait optimize` problem in Crocoddyl 3.2, check it is the same problem, solve it, time both solvers.

    python3 tools/crocoddyl_rebuild.py OUT_DIR [--threads 1] [--max-iter N] [--json FILE]

OUT_DIR is the output directory of `gait optimize` (problem.json, guess.csv, trajectory.csv, summary.json,
solver.csv and the model.urdf that problem.json names). The script

1. rebuilds every node from problem.json: the URDF with a free-flyer, contact forward dynamics with 3D/6D
   LOCAL contacts and Baumgarte gains, the costs with their weights, activations and references, semi-implicit
   Euler with the node's dt, the terminal node, x0, the torque limits as control bounds;
2. checks that it is the same problem: Crocoddyl's cost of our solution (trajectory.csv) against summary.json's
   cost (and per cost name), the one-step dynamics gaps of our controls, the contact forces, CoM and foot
   points written in trajectory.csv, and the first search direction from guess.csv (Σ‖Qu‖² against row 0 of
   solver.csv); it stops (exit 2) when a relative cost or direction difference exceeds --tolerance or a gap
   (or force, relative to the largest) exceeds --gap-tolerance, before timing anything;
3. solves it with SolverBoxFDDP from guess.csv with problem.json's solver settings (in-solve phase times from
   Crocoddyl's profiler), and times problem.calc, problem.calcDiff and the backward pass at its solution
   (median of --repeats);
4. prints a side-by-side table against summary.json and solver.csv (and writes it as JSON with --json).

Contact references. problem.json's `nodes[].contacts[]` carry the references the solver's nodes hold (derived
in build_gait_problem from x0 and the previous phases' contacts, and closed by `periodic_contacts`).
`--contact-refs json` (default) takes them as they are; `--contact-refs derived` derives them again from the
file's placements as build_gait_problem does (see `contact_references` below), a cross-check that the printed
difference shows (0 for presets without `periodic_contacts`).

Frame velocities. Pinocchio 4's LOCAL_WORLD_ALIGNED ∂v/∂q (getFrameVelocityDerivatives), which Crocoddyl's
ResidualModelFrameVelocity uses, is not the partial derivative of the LOCAL_WORLD_ALIGNED linear velocity at
fixed v that gaitopt uses (tools/README.md, pinocchio_golden.py). The LOCAL_WORLD_ALIGNED linear velocities
(toe_velocity, the 3D landing_velocity) are therefore rebuilt as a small Python residual with the exact
Jacobian (`--lwa exact`, default: a few nodes only); `--lwa local` uses the stock LOCAL velocity instead (the
same cost and gradient, another Gauss–Newton Hessian), `--lwa pinocchio` the stock LOCAL_WORLD_ALIGNED one.
The angular rows (pivot) are exact in Pinocchio and stay stock.

Threads. The Crocoddyl 3.2.1 wheel has no multithreading of its own (problem.nthreads has no effect) but links
OpenMP, through which Eigen and Pinocchio spread large products over every core: on a loaded 2-core machine
that made one node's calcDiff 50 times slower. OMP_NUM_THREADS is set to --threads (default 1) before
Crocoddyl is loaded, unless it is already set.

Smoothed barriers (`smooth_barrier`, gaitopt's softplus barrier) have no stock Crocoddyl activation: they are
rebuilt as a Python activation, fine for the cost check but slow to solve; solve a problem written with
`ground_smoothing = 0.0` and `limit_smoothing = 0.0` for the timing.
"""

import argparse
import csv
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path


def _threads(argv):
    """--threads N from the command line, before argparse (OpenMP reads OMP_NUM_THREADS when it is loaded)."""
    for i, a in enumerate(argv):
        if a == "--threads" and i + 1 < len(argv):
            return argv[i + 1]
        if a.startswith("--threads="):
            return a.split("=", 1)[1]
    return "1"


os.environ.setdefault("OMP_NUM_THREADS", _threads(sys.argv))

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
import crocoddyl  # noqa: E402

# ------------------------------------------------------------------------------------------------- inputs


def read_trajectory(path, joint_names):
    """xs (N + 1), us (N), the table and its column index of a trajectory.csv or guess.csv (the columns:
    optimizer/src/gait/trajectory.rs)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    head, body = rows[0], [[float(v) for v in r] for r in rows[1:] if r]
    col = {n: i for i, n in enumerate(head)}
    a = np.array(body)
    qcols = [f"base_{c}" for c in ("x", "y", "z", "qx", "qy", "qz", "qw")] + list(joint_names)
    vcols = [f"v_base_{c}" for c in ("vx", "vy", "vz", "wx", "wy", "wz")] + [f"v_{j}" for j in joint_names]
    ucols = [f"tau_{j}" for j in joint_names]
    q = a[:, [col[c] for c in qcols]]
    v = a[:, [col[c] for c in vcols]]
    u = a[:, [col[c] for c in ucols]]
    xs = [np.concatenate([q[k], v[k]]) for k in range(len(a))]
    us = [u[k].copy() for k in range(len(a) - 1)]
    return xs, us, a, col


def load_model(out_dir, problem):
    model = pin.buildModelFromUrdf(str(out_dir / problem["model"]), pin.JointModelFreeFlyer())
    names = list(model.names)[2:]
    if names != problem["joint_names"] or model.nq != problem["nq"] or model.nv != problem["nv"]:
        sys.exit("the URDF's joints are not problem.json's (order or size)")
    return model


# ------------------------------------------------------------------------------------------ contact references


def se3(translation, rotation_xyzw):
    x, y, z, w = rotation_xyzw
    return pin.SE3(pin.Quaternion(w, x, y, z).normalized().matrix(), np.array(translation, float))


def on_floor(m, six):
    """The placement put on the floor (z = 0); a 6D contact keeps only its heading."""
    t = m.translation.copy()
    t[2] = 0.0
    if not six:
        return pin.SE3(m.rotation.copy(), t)
    yaw = math.atan2(m.rotation[1, 0], m.rotation[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    return pin.SE3(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), t)


def relative(model, a, b):
    """Placement of frame b in frame a (frames of one joint)."""
    fa, fb = model.frames[a], model.frames[b]
    if fa.parentJoint != fb.parentJoint:
        raise ValueError(f"{fa.name} and {fb.name} are on different joints")
    return fa.placement.actInv(fb.placement)


def phases_of(problem):
    """Per phase (1-based, in order): the contacts of its first node as (frame, kind, SE3 from the file)."""
    out = {}
    for n in problem["nodes"]:
        out.setdefault(n["phase"], [(c["frame"], c["kind"], se3(c["translation"], c["rotation_xyzw"]))
                                    for c in n["contacts"]])
    return [out[p] for p in sorted(out)]


def contact_references(model, problem, derived=True):
    """Per phase: {frame: (kind, reference SE3, gains)}. Derived as gaitopt's build_gait_problem does
    (contact_references / derive_reference in optimizer/src/gait/problem.rs), or as written in the file."""
    gains = {}
    for n in problem["nodes"]:
        for c in n["contacts"]:
            gains[(n["phase"], c["frame"])] = np.array(c["baumgarte"], float)
    phases = phases_of(problem)
    fid = model.getFrameId
    refs = []
    if not derived:
        for p, cs in enumerate(phases):
            refs.append({f: (k, m, gains[(p + 1, f)]) for f, k, m in cs})
        return refs
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.array(problem["x0"][: model.nq]))
    # Phase 1: the frames at x0 put on the floor (x0 was moved onto exactly these references).
    refs.append({f: (k, on_floor(data.oMf[fid(f)], k == "6d"), gains[(1, f)]) for f, k, _ in phases[0]})
    for p, cs in enumerate(phases[1:], start=2):
        prev, cur = refs[-1], {}
        for f, k, m in cs:
            side = f[-1]
            if f in prev:  # kept
                cur[f] = (k, prev[f][1], gains[(p, f)])
            elif f.startswith("toe_") and f"sole_{side}" in prev:  # heel off: the toe where the flat sole has it
                sole = prev[f"sole_{side}"][1]
                cur[f] = (k, on_floor(sole * relative(model, fid(f"sole_{side}"), fid(f)), False), gains[(p, f)])
            elif f.startswith("sole_") and f"heel_{side}" in prev:  # foot flat: about the heel, pattern heading
                rot = on_floor(m, True).rotation
                off = relative(model, fid(f"heel_{side}"), fid(f)).translation
                cur[f] = (k, on_floor(pin.SE3(rot, prev[f"heel_{side}"][1].translation + rot @ off), True),
                          gains[(p, f)])
            else:
                cur[f] = (k, m, gains[(p, f)])
        refs.append(cur)
    return refs


def reference_differences(model, problem):
    """How far problem.json's contact placements are from the derived references (largest translation, m), and
    the derived references from the landing costs' (which hold the solver's references of the contacts that a
    node creates): the second should be 0."""
    derived = contact_references(model, problem, True)
    written = contact_references(model, problem, False)
    file_vs = max(np.linalg.norm(derived[p][f][1].translation - written[p][f][1].translation)
                  for p in range(len(derived)) for f in derived[p])
    landing = 0.0
    for n in problem["nodes"]:
        for c in n["costs"]:
            f = c["name"][len("landing_"):]
            if c["name"].startswith("landing_") and not n["terminal"] and f in derived[n["phase"] - 1]:
                ref = c["residual"]["reference"]
                t = np.array(ref["translation"] if isinstance(ref, dict) else ref)
                landing = max(landing, np.abs(derived[n["phase"] - 1][f][1].translation - t).max())
    return {"file_vs_derived_m": float(file_vs), "derived_vs_landing_costs_m": float(landing)}


# ----------------------------------------------------------------------------------- activations, residuals


def bound(values, infinite):
    """JSON bounds, null meaning `infinite`."""
    return np.array([infinite if v is None else float(v) for v in values])


class ActivationSmoothBarrier(crocoddyl.ActivationModelAbstract):
    """gaitopt's SmoothBarrier (optimizer/src/ocp/costs/activation.rs): per side ½(δ·softplus(z))², z the
    violation over δ. For the cost check only (Python: slow)."""

    def __init__(self, lb, ub, delta):
        crocoddyl.ActivationModelAbstract.__init__(self, len(lb))
        self.lb, self.ub, self.delta = np.array(lb), np.array(ub), float(delta)

    def _sides(self, r):
        a, g, h = np.zeros_like(r), np.zeros_like(r), np.zeros_like(r)
        for sign, z in ((-1.0, (self.lb - r) / self.delta), (1.0, (r - self.ub) / self.delta)):
            ok = np.isfinite(z)
            z = np.where(ok, z, 0.0)
            e = self.delta * np.logaddexp(0.0, z)
            s = 0.5 * (1.0 + np.tanh(0.5 * z))
            a += np.where(ok, 0.5 * e * e, 0.0)
            g += np.where(ok, sign * e * s, 0.0)
            h += np.where(ok, s * s + e * s * (1.0 - s) / self.delta, 0.0)
        return a, g, h

    def calc(self, data, r):
        data.a_value = float(self._sides(np.asarray(r))[0].sum())

    def calcDiff(self, data, r):
        _, g, h = self._sides(np.asarray(r))
        data.Ar[:] = g
        data.Arr = np.diag(h)


def make_activation(act, nr, rows=None):
    """The Crocoddyl activation of an activation entry of problem.json. `rows`: the residual rows the entry
    acts on, inside an nr-dimensional residual (the others get weight 0 / infinite bounds)."""
    kind = act["kind"]
    rows = list(range(nr)) if rows is None else rows

    def spread(values, fill):
        out = np.full(nr, fill, float)
        out[rows] = values
        return out

    if kind == "quadratic":
        if len(rows) == nr:
            return crocoddyl.ActivationModelQuad(nr)
        return crocoddyl.ActivationModelWeightedQuad(spread(np.ones(len(rows)), 0.0))
    if kind == "weighted_quadratic":
        return crocoddyl.ActivationModelWeightedQuad(spread(np.array(act["weights"], float), 0.0))
    lb = spread(bound(act["lower"], -math.inf), -math.inf)
    ub = spread(bound(act["upper"], math.inf), math.inf)
    if kind == "quadratic_barrier":
        bounds = crocoddyl.ActivationBounds(lb, ub)
        if len(rows) == nr:
            return crocoddyl.ActivationModelQuadraticBarrier(bounds)
        return crocoddyl.ActivationModelWeightedQuadraticBarrier(bounds, spread(np.ones(len(rows)), 0.0))
    if kind == "smooth_barrier":
        if len(rows) != nr:
            raise NotImplementedError("smooth barrier on part of a residual")
        return ActivationSmoothBarrier(lb, ub, act["delta"])
    raise NotImplementedError(f"activation {kind}")


class ResidualLinearVelocityWorldAligned(crocoddyl.ResidualModelAbstract):
    """A frame's linear velocity in LOCAL_WORLD_ALIGNED axes, r = R v_lin (LOCAL), with the exact Jacobian
    R (∂v_lin/∂x − [v_lin]ₓ J_ang on the q columns): Pinocchio 4's LOCAL_WORLD_ALIGNED ∂v/∂q, which the stock
    ResidualModelFrameVelocity uses, is another derivative (module docs). Python: used on a few nodes only."""

    def __init__(self, state, frame, nu):
        crocoddyl.ResidualModelAbstract.__init__(self, state, 3, nu, True, True, False)
        self.model, self.frame, self.nv = state.pinocchio, frame, state.nv

    def calc(self, data, x, u=None):
        pd = data.shared.pinocchio
        data.r[:] = pin.getFrameVelocity(self.model, pd, self.frame, pin.LOCAL_WORLD_ALIGNED).linear

    def calcDiff(self, data, x, u=None):
        pd, f, nv = data.shared.pinocchio, self.frame, self.nv
        dq, dv = pin.getFrameVelocityDerivatives(self.model, pd, f, pin.LOCAL)
        jw = pin.getFrameJacobian(self.model, pd, f, pin.LOCAL)[3:]
        vl = pin.getFrameVelocity(self.model, pd, f, pin.LOCAL).linear
        rot = pd.oMf[f].rotation
        data.Rx[:, :nv] = rot @ (dq[:3] - pin.skew(vl) @ jw)
        data.Rx[:, nv:] = rot @ dv[:3]


FRAMES = {"LOCAL": pin.LOCAL, "LOCAL_WORLD_ALIGNED": pin.LOCAL_WORLD_ALIGNED, "WORLD": pin.WORLD}
PYTHON_RESIDUALS = []  # names of the costs rebuilt with a Python residual
PARTS = {"linear": [0, 1, 2], "angular": [3, 4, 5], "full": [0, 1, 2, 3, 4, 5]}


def make_cost(state, nu, cost, lwa):
    """A CostModelResidual for one cost entry of problem.json."""
    res, act = cost["residual"], cost["activation"]
    kind = res["kind"]
    fid = state.pinocchio.getFrameId
    rows = None
    if kind == "com_position":
        r = crocoddyl.ResidualModelCoMPosition(state, np.array(res["reference"]), nu)
    elif kind == "frame_translation":
        r = crocoddyl.ResidualModelFrameTranslation(state, fid(res["frame"]), np.array(res["reference"]), nu)
    elif kind == "frame_placement":
        ref = res["reference"]
        m = pin.SE3(np.array(ref["rotation"], float), np.array(ref["translation"], float))
        r = crocoddyl.ResidualModelFramePlacement(state, fid(res["frame"]), m, nu)
    elif kind == "frame_velocity":
        rf, rows = res["reference_frame"], PARTS[res["part"]]
        vref = np.array(res["reference"], float)
        lwa_linear = rf == "LOCAL_WORLD_ALIGNED" and res["part"] == "linear" and not vref.any()
        if lwa_linear and lwa == "exact":
            r, rows = ResidualLinearVelocityWorldAligned(state, fid(res["frame"]), nu), None
            PYTHON_RESIDUALS.append(cost["name"])
        else:
            if lwa_linear and lwa == "local" and act["kind"] == "quadratic":
                rf = "LOCAL"  # the same cost (‖R v‖ = ‖v‖) and gradient, another Gauss–Newton Hessian
            r = crocoddyl.ResidualModelFrameVelocity(state, fid(res["frame"]), pin.Motion(vref), FRAMES[rf], nu)
    elif kind == "state":
        r = crocoddyl.ResidualModelState(state, np.array(res["reference"]), nu)
    elif kind == "control":
        r = crocoddyl.ResidualModelControl(state, np.array(res["reference"]))
    else:
        # contact_force, contact_friction_cone (preset physical: a CoP polygon, world-aligned point cones)
        raise NotImplementedError(f"residual {kind} (preset physical) is not rebuilt")
    return crocoddyl.CostModelResidual(state, make_activation(act, r.nr, rows), r)


# ------------------------------------------------------------------------------------------------ problem


def build(model, problem, refs, lwa="exact"):
    state = crocoddyl.StateMultibody(model)
    actuation = crocoddyl.ActuationModelFloatingBase(state)
    nu = actuation.nu
    limits = problem.get("torque_limits")
    running, terminal = [], None
    for node in problem["nodes"]:
        phase_refs = refs[node["phase"] - 1]
        contacts = crocoddyl.ContactModelMultiple(state, nu)
        for c in node["contacts"]:
            kind, ref, gains = phase_refs[c["frame"]]
            f = model.getFrameId(c["frame"])
            if kind == "6d":
                cm = crocoddyl.ContactModel6D(state, f, ref, pin.LOCAL, nu, gains)
            else:
                cm = crocoddyl.ContactModel3D(state, f, ref.translation.copy(), pin.LOCAL, nu, gains)
            contacts.addContact(c["frame"], cm)
        costs = crocoddyl.CostModelSum(state, nu)
        for cost in node["costs"]:
            costs.addCost(cost["name"], make_cost(state, nu, cost, lwa), cost["weight"])
        # Exact KKT (no damping); no contact-force derivatives (no force cost is rebuilt).
        dam = crocoddyl.DifferentialActionModelContactFwdDynamics(state, actuation, contacts, costs, 0.0, False)
        iam = crocoddyl.IntegratedActionModelEuler(dam, 0.0 if node["terminal"] else node["dt"])
        if node["terminal"]:
            terminal = iam
        else:
            if limits is not None:
                iam.u_lb = -np.array(limits)
                iam.u_ub = np.array(limits)
            running.append(iam)
    return crocoddyl.ShootingProblem(np.array(problem["x0"]), running, terminal)


# ---------------------------------------------------------------------------------------- same problem?


def relerr(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


def check_same(problem, model, xs, us, traj, col, cost_ours, nodes):
    """Crocoddyl at our solution against what gaitopt wrote."""
    cost = problem.calc(xs, us)
    state = problem.runningModels[0].state
    per_cost = {}
    gaps, force_err, force_max = 0.0, 0.0, 0.0
    for t, (m, d) in enumerate(zip(problem.runningModels, problem.runningDatas)):
        dd = d.differential
        for name, item in dd.costs.costs.todict().items():
            per_cost[name] = per_cost.get(name, 0.0) + m.dt * m.differential.costs.costs[name].weight * item.cost
        gaps = max(gaps, np.abs(state.diff(xs[t + 1], d.xnext)).max())
        pdata = dd.multibody.pinocchio
        for name, c in dd.multibody.contacts.contacts.todict().items():
            f = c.f  # in the contact frame (LOCAL); c.fext is in the joint frame
            rot = pdata.oMf[model.getFrameId(name)].rotation
            mine = np.concatenate([rot @ f.linear, rot @ f.angular])
            k = 6 if f"f_{name}_tx" in col and m.differential.contacts.contacts[name].contact.nc == 6 else 3
            comps = ["fx", "fy", "fz", "tx", "ty", "tz"][:k]
            theirs = np.array([traj[t, col[f"f_{name}_{c_}"]] for c_ in comps])
            force_err = max(force_err, np.abs(mine[:k] - theirs).max())
            force_max = max(force_max, np.abs(theirs).max())
    dT, mT = problem.terminalData, problem.terminalModel
    for name, item in dT.differential.costs.costs.todict().items():
        per_cost[name] = per_cost.get(name, 0.0) + mT.differential.costs.costs[name].weight * item.cost
    # CoM and foot points of every row (pure kinematics of the model and q).
    data = model.createData()
    kin = 0.0
    for k, x in enumerate(xs):
        q = x[: model.nq]
        com = pin.centerOfMass(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        kin = max(kin, np.abs(com - traj[k, [col["com_x"], col["com_y"], col["com_z"]]]).max())
        for p in ("heel_r", "toe_r", "heel_l", "toe_l"):
            pt = data.oMf[model.getFrameId(p)].translation
            kin = max(kin, np.abs(pt - traj[k, [col[f"{p}_{c}"] for c in "xyz"]]).max())
    # Full rollout of our controls from x0: one-step errors grow along the horizon (for information).
    roll = problem.rollout(us)
    drift = max(np.abs(state.diff(a, b)).max() for a, b in zip(xs, roll))
    return {
        "cost_crocoddyl": cost,
        "cost_gaitopt": cost_ours,
        "cost_relative_difference": relerr(cost, cost_ours),
        "per_cost": dict(sorted(per_cost.items(), key=lambda kv: -kv[1])),
        "per_cost_sum_relative_difference": relerr(sum(per_cost.values()), cost),
        "max_one_step_gap": gaps,
        "max_force_difference_N": force_err,
        "max_force_N": force_max,
        "max_com_feet_difference_m": kin,
        "rollout_drift": drift,
        "nodes": nodes,
    }


# -------------------------------------------------------------------------------------------------- solve


def configure(solver, settings):
    solver.th_stop = settings["th_stop"]
    solver.reg_incFactor = settings["reg_factor"]
    solver.reg_decFactor = settings["reg_factor"]
    solver.reg_min = settings["reg_min"]
    solver.reg_max = settings["reg_max"]
    solver.th_stepDec = settings["th_stepdec"]
    solver.th_stepInc = settings["th_stepinc"]
    solver.th_grad = settings["th_grad"]
    solver.th_acceptStep = settings["th_acceptstep"]
    solver.th_acceptNegStep = settings["th_acceptnegstep"]
    solver.alphas = list(settings["alphas"])


class Log(crocoddyl.CallbackAbstract):
    """Per-iteration figures, and when the iterate first met gaitopt's criterion (Σ‖Qu‖² < th_stop, feasible):
    Crocoddyl 3.2's own `stop` is the expected reduction |d1 + ½ d2|. Costs about 0.1 ms an iteration."""

    def __init__(self, th_stop):
        crocoddyl.CallbackAbstract.__init__(self)
        self.th_stop, self.rows, self.t0, self.met = th_stop, [], time.perf_counter(), None

    def __call__(self, s):
        qu2 = sum(float(q @ q) for q in s.Qu)
        t = time.perf_counter() - self.t0
        self.rows.append({"iter": s.iter, "cost": s.cost, "stop": s.stop, "sum_qu2": qu2, "step": s.stepLength,
                          "ffeas": s.ffeas, "preg": s.preg, "d1": float(s.d[0]), "d2": float(s.d[1]),
                          "feasible": s.isFeasible, "t": t})
        if self.met is None and s.isFeasible and qu2 < self.th_stop:
            self.met = {"iterations": s.iter + 1, "cost": s.cost, "s": t}


def watch(name):
    """Total (s) and count of one of Crocoddyl's stopwatches."""
    total, avg = crocoddyl.stop_watch_get_total_time(name), crocoddyl.stop_watch_get_average_time(name)
    return total, (round(total / avg) if avg > 0 else 0)


def solve(problem, xs0, us0, settings, max_iter, profile):
    solver = crocoddyl.SolverBoxFDDP(problem)
    configure(solver, settings)
    log = Log(settings["th_stop"])
    solver.setCallbacks([log])
    if profile:
        crocoddyl.stop_watch_reset_all()
        crocoddyl.enable_profiler()
    log.t0 = t0 = time.perf_counter()
    c0 = time.process_time()
    converged = solver.solve(xs0, us0, max_iter, False, settings["reg_init"])
    total = time.perf_counter() - t0
    cpu = time.process_time() - c0
    crocoddyl.disable_profiler()
    iterations = solver.iter + 1 if converged else solver.iter
    met = log.met or {"iterations": None, "cost": None, "s": None}
    phases = {}
    if profile:
        n = problem.T
        (cd, ncd), (bw, nbw), (ts, nts) = (watch(k) for k in (
            "ShootingProblem::calcDiff", "SolverDDP::backwardPass", "SolverDDP::tryStep"))
        phases = {"solve_calc_diff_s": cd, "solve_backward_s": bw, "solve_try_step_s": ts, "rollouts": nts,
                  "us_solve_calc_diff_per_node": 1e6 * cd / max(ncd * (n + 1), 1),
                  "us_solve_backward_per_node": 1e6 * bw / max(nbw * n, 1),
                  "us_solve_rollout_per_node": 1e6 * ts / max(nts * (n + 1), 1)}
    return solver, {
        "status": "converged" if converged else ("max_iterations" if solver.iter >= max_iter else "stopped"),
        "iterations": iterations,
        "cost": solver.cost,
        "stop": solver.stop,
        "stop_sum_qu2": log.rows[-1]["sum_qu2"] if log.rows else None,
        "ffeas": solver.ffeas,
        "total_s": total,
        "ms_per_iteration": 1e3 * total / max(iterations, 1),
        "cpu_s": cpu,  # CPU time of this process: less sensitive to other processes than the wall clock
        "sum_qu2_criterion": met,
        **phases,
    }, log.rows


def first_direction(problem, xs, us, settings, ours_row0):
    """Crocoddyl's first search direction from the guess against gaitopt's (solver.csv row 0): Σ‖Qu‖² checks
    the derivatives and the Riccati sweep of both at an infeasible point (no box-QP yet)."""
    s = crocoddyl.SolverBoxFDDP(problem)
    configure(s, settings)
    s.setCandidate(xs, us, False)
    s.preg = s.dreg = settings["reg_init"]
    s.computeDirection(True)
    qu2 = sum(float(q @ q) for q in s.Qu)
    return {"sum_qu2_crocoddyl": qu2, "sum_qu2_gaitopt": ours_row0,
            "sum_qu2_relative_difference": relerr(qu2, ours_row0)}


def median_time(fn, repeats):
    fn()  # warm-up
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def time_phases(problem, solver, repeats):
    xs, us = list(solver.xs), list(solver.us)
    n = problem.T
    calc = median_time(lambda: problem.calc(xs, us), repeats)
    calc_diff = median_time(lambda: problem.calcDiff(xs, us), repeats)
    backward = median_time(solver.backwardPass, repeats)
    return {
        "us_at_solution_calc_per_node": 1e6 * calc / (n + 1),
        "us_at_solution_calc_diff_per_node": 1e6 * calc_diff / (n + 1),
        "us_at_solution_backward_per_node": 1e6 * backward / n,
    }


def ours(out_dir, summary, nodes, alphas):
    """gaitopt's figures from summary.json (whole-solve sums) and solver.csv (line-search trials)."""
    t = summary["timings"]
    it = summary["iterations"]
    with open(out_dir / "solver.csv", newline="") as f:
        log = list(csv.DictReader(f))
    rollouts, evals = 0, 2  # evaluations of every node: the guess and the final iterate, then per iteration
    for r in log:
        if r["accepted"] == "true":
            rollouts += alphas.index(float(r["step"])) + 1
        else:
            rollouts += len(alphas)
            evals += 1  # the current iterate again
    last = log[-1]
    d1, step = float(last["grad"]), float(last["step"])
    d2 = 2.0 * (float(last["dv_exp"]) / step - d1) / step
    return {
        "status": summary["status"],
        "iterations": it,
        "cost": summary["cost"],
        "stop": summary["stop"],
        "expected_reduction_last": abs(d1 + 0.5 * d2),
        "sum_qu2_criterion": {"iterations": it if summary["converged"] else None, "cost": summary["cost"],
                              "s": t["total"] if summary["converged"] else None},
        "ffeas": summary["ffeas"],
        "total_s": t["total"],
        "ms_per_iteration": 1e3 * t["per_iteration"],
        "rollouts": rollouts,
        # calc: rollouts and whole evaluations; calc_diff: once an iteration; backward: once an iteration
        # (a failed sweep retried with more regularization is not in solver.csv: rare, not counted).
        "us_calc_per_node": 1e6 * t["calc"] / ((rollouts + evals) * (nodes + 1)),
        "us_solve_rollout_per_node": 1e6 * (t["calc"] + t["forward"]) / ((rollouts + evals) * (nodes + 1)),
        "us_solve_calc_diff_per_node": 1e6 * t["calc_diff"] / (it * (nodes + 1)),
        "us_solve_backward_per_node": 1e6 * t["backward"] / (it * nodes),
    }


# --------------------------------------------------------------------------------------------------- main


def load_text():
    return "load average %.2f %.2f %.2f" % os.getloadavg()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out_dir", type=Path, help="output directory of `gait optimize`")
    ap.add_argument("--threads", type=int, default=1,
                    help="problem.nthreads and OMP_NUM_THREADS (default 1; module docs)")
    ap.add_argument("--max-iter", type=int, help="iteration limit (default: problem.json's)")
    ap.add_argument("--json", type=Path, help="write the figures to this file")
    ap.add_argument("--repeats", type=int, default=20, help="repetitions of each per-node timing (median)")
    ap.add_argument("--tolerance", type=float, default=1e-8,
                    help="largest relative difference of the cost and of the first direction's Σ‖Qu‖² accepted")
    ap.add_argument("--gap-tolerance", type=float, default=1e-8,
                    help="largest one-step gap (and force difference relative to the largest force) accepted")
    ap.add_argument("--contact-refs", choices=["derived", "json"], default="json",
                    help="contact references: as problem.json writes them (the solver's), or derived again from them")
    ap.add_argument("--lwa", choices=["exact", "local", "pinocchio"], default="exact",
                    help="LOCAL_WORLD_ALIGNED linear velocity residuals: exact derivatives (a Python residual), "
                         "as the LOCAL velocity (stock; same cost, other Gauss–Newton Hessian), or stock "
                         "LOCAL_WORLD_ALIGNED (Pinocchio's ∂v/∂q convention)")
    ap.add_argument("--check-only", action="store_true", help="stop after the problem check")
    ap.add_argument("--log", action="store_true", help="write Crocoddyl's iterations into the --json file")
    ap.add_argument("--no-profile", action="store_true",
                    help="solve without Crocoddyl's profiler (no 'solve' rows for Crocoddyl)")
    a = ap.parse_args()

    # libcrocoddyl 3.2.1 inlines Pinocchio's data layout: with libpinocchio 4.1 its contact models crash.
    if crocoddyl.__version__.startswith("3.2.") and pin.__version__.startswith("4.1."):
        sys.exit(f"Crocoddyl {crocoddyl.__version__} crashes with Pinocchio {pin.__version__} (segfault in "
                 "ContactModel3D::calc): install tools/requirements-crocoddyl.txt (pin 4.0.0) in a venv")
    d = a.out_dir
    problem_json = json.loads((d / "problem.json").read_text())
    summary = json.loads((d / "summary.json").read_text())
    model = load_model(d, problem_json)
    joints = problem_json["joint_names"]
    refs = contact_references(model, problem_json, a.contact_refs == "derived")
    problem = build(model, problem_json, refs, a.lwa)
    if a.threads > 1:
        problem.nthreads = a.threads  # the wheel warns that it has no multithreading support
    n = problem.T
    print(f"{d}: {problem_json['subject']} {problem_json['preset']}, {n} running nodes, nq {model.nq}, "
          f"nv {model.nv}, nu {problem.runningModels[0].nu}; Crocoddyl {crocoddyl.__version__}, Pinocchio "
          f"{pin.__version__}, problem.nthreads = {problem.nthreads}, OMP_NUM_THREADS = "
          f"{os.environ['OMP_NUM_THREADS']}; Python residuals: {len(PYTHON_RESIDUALS)} "
          f"({', '.join(sorted(set(PYTHON_RESIDUALS))) or 'none'})")

    # 1. The same problem?
    xs, us, traj, col = read_trajectory(d / "trajectory.csv", joints)
    if len(xs) != n + 1:
        sys.exit(f"trajectory.csv has {len(xs)} rows, the problem {n + 1} nodes")
    check = check_same(problem, model, xs, us, traj, col, summary["cost"], n)
    check["contact_references"] = reference_differences(model, problem_json)
    worst = max(check["cost_relative_difference"], check["per_cost_sum_relative_difference"])
    # The cost alone does not see the contact references (no cost of the paper preset depends on them): the
    # one-step gaps and the forces do.
    dyn = max(check["max_one_step_gap"], check["max_force_difference_N"] / max(check["max_force_N"], 1.0))
    print(f"\ncost of our solution: Crocoddyl {check['cost_crocoddyl']:.15g}, "
          f"gaitopt {check['cost_gaitopt']:.15g}, relative difference {check['cost_relative_difference']:.2e}")
    print(f"one-step dynamics gaps of our controls (Crocoddyl's step vs our next state): "
          f"{check['max_one_step_gap']:.2e}; full rollout drift {check['rollout_drift']:.2e}")
    print(f"contact forces vs trajectory.csv: {check['max_force_difference_N']:.2e} N (largest force "
          f"{check['max_force_N']:.0f} N); CoM and foot points: {check['max_com_feet_difference_m']:.2e} m")
    cr = check["contact_references"]
    print(f"contact references ({a.contact_refs}): problem.json's are up to "
          f"{cr['file_vs_derived_m']:.4f} m from the ones derived again; derived vs the landing costs' references: "
          f"{cr['derived_vs_landing_costs_m']:.1e} m")
    print("cost by name (Crocoddyl, our solution):")
    for name, v in check["per_cost"].items():
        print(f"  {name:<28} {v:.10g}")
    settings = problem_json["solver"]["settings"]
    gx, gu, _, _ = read_trajectory(d / "guess.csv", joints)
    with open(d / "solver.csv", newline="") as f:
        row0 = next(csv.DictReader(f))
    first = first_direction(problem, gx, gu, settings, float(row0["stop"]))
    check["first_direction"] = first
    print(f"first search direction from guess.csv: Σ‖Qu‖² Crocoddyl {first['sum_qu2_crocoddyl']:.13g}, "
          f"gaitopt {first['sum_qu2_gaitopt']:.13g} (solver.csv row 0), relative difference "
          f"{first['sum_qu2_relative_difference']:.2e}")
    worst = max(worst, first["sum_qu2_relative_difference"])
    results = {"out_dir": str(d), "subject": problem_json["subject"], "preset": problem_json["preset"],
               "contact_refs": a.contact_refs, "lwa": a.lwa, "threads": a.threads,
               "omp_num_threads": os.environ["OMP_NUM_THREADS"], "python_residuals": len(PYTHON_RESIDUALS),
               "versions": {"crocoddyl": crocoddyl.__version__, "pinocchio": pin.__version__}, "check": check}
    if worst > a.tolerance or dyn > a.gap_tolerance:
        print(f"\nNOT the same problem: relative cost or direction difference {worst:.2e} "
              f"(tolerance {a.tolerance:.0e}), "
              f"gaps or relative forces {dyn:.2e} (tolerance {a.gap_tolerance:.0e}); not timing.")
        if a.json:
            a.json.write_text(json.dumps(results, indent=2))
        return 2
    if a.check_only:
        if a.json:
            a.json.write_text(json.dumps(results, indent=2))
        return 0

    # 2. The solve, with our settings from our guess.
    max_iter = a.max_iter if a.max_iter is not None else settings["max_iter"]
    load_before = load_text()
    solver, croc, log = solve(problem, gx, gu, settings, max_iter, not a.no_profile)
    croc.update(time_phases(problem, solver, a.repeats))
    load_after = load_text()
    mine = ours(d, summary, n, list(settings["alphas"]))
    results.update({"crocoddyl": croc, "gaitopt": mine, "load_before": load_before, "load_after": load_after})
    if a.log:
        results["crocoddyl_log"] = log

    # 3. Side by side.
    print(f"\nBox-FDDP from guess.csv, th_stop {settings['th_stop']:g}, max_iter {max_iter}, one thread "
          f"({load_before} before, {load_after} after the Crocoddyl solve; its CPU time {croc['cpu_s']:.2f} s, "
          f"wall {croc['total_s']:.2f} s)")

    def f(v, fmt):
        return "—" if v is None else fmt.format(v)

    gq, cq = mine["sum_qu2_criterion"], croc["sum_qu2_criterion"]
    rows = [
        ("status", mine["status"], croc["status"], "{}", False),
        ("iterations", mine["iterations"], croc["iterations"], "{}", False),
        ("stop (own criterion)", mine["stop"], croc["stop"], "{:.3e}", False),
        ("cost", mine["cost"], croc["cost"], "{:.10g}", False),
        ("total s", mine["total_s"], croc["total_s"], "{:.2f}", True),
        ("ms / iteration", mine["ms_per_iteration"], croc["ms_per_iteration"], "{:.1f}", True),
        ("Σ‖Qu‖²<th_stop: iter.", gq["iterations"], cq["iterations"], "{}", False),
        ("Σ‖Qu‖²<th_stop: s", gq["s"], cq["s"], "{:.2f}", True),
        ("solve calcDiff µs/node", mine["us_solve_calc_diff_per_node"], croc.get("us_solve_calc_diff_per_node"),
         "{:.1f}", True),
        ("solve backward µs/node", mine["us_solve_backward_per_node"], croc.get("us_solve_backward_per_node"),
         "{:.1f}", True),
        ("solve rollout µs/node", mine["us_solve_rollout_per_node"], croc.get("us_solve_rollout_per_node"),
         "{:.1f}", True),
        ("solve calc µs/node", mine["us_calc_per_node"], None, "{:.1f}", False),
        ("at sol. calc µs/node", None, croc["us_at_solution_calc_per_node"], "{:.1f}", False),
        ("at sol. calcDiff µs/node", None, croc["us_at_solution_calc_diff_per_node"], "{:.1f}", False),
        ("at sol. backward µs/node", None, croc["us_at_solution_backward_per_node"], "{:.1f}", False),
    ]
    print(f"{'':<26}{'gaitopt':>16}{'Crocoddyl':>16}{'ratio':>8}")
    for label, g, c, fmt, ratio in rows:
        r = f"{g / c:8.2f}" if ratio and g is not None and c else ""
        print(f"{label:<26}{f(g, fmt):>16}{f(c, fmt):>16}{r}")
    print("ratio = gaitopt / Crocoddyl (below 1: gaitopt is faster). Own criterion: gaitopt Σ‖Qu‖², Crocoddyl 3.2 "
          "the expected reduction |d1 + ½d2|. 'solve' rows: averages over the solve (gaitopt: summary.json and "
          "solver.csv; Crocoddyl: its profiler); rollout = a line-search trial, node evaluation and integration. "
          "'at sol.': Crocoddyl's problem.calc, problem.calcDiff, backwardPass at its solution, median of "
          f"{a.repeats}.")
    if a.json:
        a.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
