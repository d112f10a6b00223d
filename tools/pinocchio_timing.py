#!/usr/bin/env python3
"""Pinocchio's speed on a URDF model, as a yardstick for gaitopt's Rust dynamics.

Usage:
    python3 tools/pinocchio_timing.py URDF [--calls 2000] [--contacts sole_r,sole_l] [--seed 1]

For each algorithm, prints the median wall time per call (µs) over CALLS calls on the model (free-flyer root, as
`pin.buildModelFromUrdf(URDF, pin.JointModelFreeFlyer())`), the median of the same call on a one-body free-flyer
model (the Python binding overhead plus a trivial computation), and their difference, the estimate of the C++
cost. Contact dynamics uses two 6D contacts (LOCAL frames) at the named frames, through `pin.constraintDynamics`
(Pinocchio's proximal contact solver, zero compliance), then `pin.computeConstraintDynamicsDerivatives`; the KKT row
is `pin.forwardDynamics` with a given contact Jacobian and drift (it calls computeAllTerms inside). Its overhead
model has one 6D contact on its single body.

The numbers depend on the machine and its load: do not commit them.
"""

import argparse
import statistics
import sys
import time

import numpy as np
import pinocchio as pin


def median_us(fn, calls):
    """Median wall time of `fn()` in µs over `calls` calls, after a short warm-up."""
    for _ in range(min(100, calls)):
        fn()
    samples = []
    clock = time.perf_counter_ns
    for _ in range(calls):
        t0 = clock()
        fn()
        samples.append(clock() - t0)
    return statistics.median(samples) / 1e3


def one_body_model():
    """A single rigid body on a free-flyer, with a frame `tip` for a contact."""
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root_joint")
    inertia = pin.Inertia(2.0, np.array([0.01, 0.02, -0.03]), np.diag([0.03, 0.04, 0.05]))
    model.appendBodyToJoint(j, inertia, pin.SE3.Identity())
    model.addFrame(pin.Frame("tip", j, pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.1])), pin.FrameType.OP_FRAME))
    return model


def frame_id(model, name):
    """Id of the first frame called `name`."""
    for k, f in enumerate(model.frames):
        if f.name == name:
            return k
    sys.exit(f"model has no frame named {name!r}")


def contact_models(model, frames):
    """6D rigid contacts (LOCAL) at `frames`."""
    out = []
    for name in frames:
        f = model.frames[frame_id(model, name)]
        out.append(pin.RigidConstraintModel(pin.ContactType.CONTACT_6D, model, f.parentJoint, f.placement, pin.LOCAL))
    return out


def benchmarks(model, frames, rng):
    """name → zero-argument callable, on `model` at one random state."""
    data = model.createData()
    q = pin.randomConfiguration(model)
    v = rng.standard_normal(model.nv)
    a = rng.standard_normal(model.nv)
    tau = rng.standard_normal(model.nv)

    contacts = contact_models(model, frames)
    cdatas = [c.createData() for c in contacts]
    pin.initConstraintDynamics(model, data, contacts, cdatas)
    prox = pin.ProximalSettings(1e-12, 1e-12, 0.0, 1)
    cdata = model.createData()
    pin.initConstraintDynamics(model, cdata, contacts, cdatas)
    pin.constraintDynamics(model, cdata, q, v, tau, contacts, cdatas, prox)

    pin.computeJointJacobians(model, data, q)
    jc = np.vstack([pin.getFrameJacobian(model, data, frame_id(model, n), pin.LOCAL) for n in frames])
    gamma = rng.standard_normal(jc.shape[0])
    fdata = model.createData()

    return {
        "rnea": lambda: pin.rnea(model, data, q, v, a),
        "aba": lambda: pin.aba(model, data, q, v, tau),
        "crba": lambda: pin.crba(model, data, q),
        "computeRNEADerivatives": lambda: pin.computeRNEADerivatives(model, data, q, v, a),
        "computeABADerivatives": lambda: pin.computeABADerivatives(model, data, q, v, tau),
        f"constraintDynamics ({len(frames)}×6D)": lambda: pin.constraintDynamics(
            model, cdata, q, v, tau, contacts, cdatas, prox
        ),
        f"constraintDynamics + its derivatives ({len(frames)}×6D)": lambda: (
            pin.constraintDynamics(model, cdata, q, v, tau, contacts, cdatas, prox),
            pin.computeConstraintDynamicsDerivatives(model, cdata, contacts, cdatas, prox),
        ),
        f"forwardDynamics KKT ({len(frames)}×6D, given J, γ)": lambda: pin.forwardDynamics(
            model, fdata, q, v, tau, jc, gamma, 0.0
        ),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("urdf")
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--contacts", default="sole_r,sole_l", help="two frame names for the 6D contacts")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    frames = [f for f in args.contacts.split(",") if f]

    model = pin.buildModelFromUrdf(args.urdf, pin.JointModelFreeFlyer())
    lower = model.lowerPositionLimit.copy()
    upper = model.upperPositionLimit.copy()
    lower[:3], upper[:3] = -1.0, 1.0
    model.lowerPositionLimit, model.upperPositionLimit = lower, upper
    pin.seed(args.seed)
    rng = np.random.default_rng(args.seed)

    full = benchmarks(model, frames, rng)
    base = benchmarks(one_body_model(), ["tip"], rng)
    # The overhead of a contact call is measured with one contact on the one-body model: same calls, one contact.
    base_by_kind = {name.split(" (")[0]: fn for name, fn in base.items()}

    print(f"Pinocchio {pin.__version__}, {args.urdf}: nq={model.nq}, nv={model.nv}, {args.calls} calls, median µs/call")
    print(f"{'algorithm':<58} {'model':>9} {'one-body':>9} {'net':>9}")
    for name, fn in full.items():
        t = median_us(fn, args.calls)
        t0 = median_us(base_by_kind[name.split(" (")[0]], args.calls)
        print(f"{name:<58} {t:>9.2f} {t0:>9.2f} {t - t0:>9.2f}")


if __name__ == "__main__":
    main()
