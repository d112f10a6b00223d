#!/usr/bin/env python3
"""How well can a plan on the model's rigid feet correlate with OLI? (issue 20's Pearson r target.)

For the Table I coordinates, Pearson r against OLI's trial (OLI_F_3.mot) over one stride from each side's heel
strike (as the report aligns them) of:
  plan    - a plan's trajectory.csv (from the same heel strike, its own phase times);
  knots   - the pattern's knot postures (start, mid, end of each phase), piecewise linear in time: what the
            problem's posture targets can resolve;
  fitted  - the same knots after `gait optimize` moved them onto the phase's contacts (problem.json
            `knot_fit`, the rigid feet flat on the floor): the targets the optimizer tracks.
The trial is smoothed by a 5-sample moving average (25 ms; the pattern used a 16 Hz Butterworth).
Usage: tools/targets_r.py PLAN_DIR [PLAN_DIR ...]   (needs numpy; e.g. .venv/bin/python)
"""
import csv, json, sys, tomllib
import numpy as np

REF = "../shared/reference/laas_OLI_walk/OLI_F_3.mot"
PATTERN = "models/gaits/oli_walk.toml"
JOINTS = ["hip_flexion", "hip_adduction", "hip_rotation", "knee_angle", "ankle_angle", "subtalar_angle"]


def trial():
    lines = open(REF).read().splitlines()
    h = next(i for i, l in enumerate(lines) if l.strip() == "endheader")
    cols = lines[h + 1].split()
    d = np.array([[float(x) for x in l.split()] for l in lines[h + 2:]])
    d = d[d[:, 0] >= 0.035]
    return cols, d


def smooth(y):
    return np.convolve(np.pad(y, 2, mode="edge"), np.ones(5) / 5, mode="valid")


def main(dirs):
    pat = tomllib.load(open(PATTERN, "rb"))
    names = pat["joint_names"]
    phases = pat["phases"]
    dur = np.array([p["duration"] for p in phases])
    t0, period = pat["meta"]["trial_cycle_start"], float(dur.sum())
    ends = np.cumsum(dur)  # phase ends, cycle time from right foot flat
    starts = ends - dur
    # Heel strikes in cycle time: right at the start of phase 8, left at the start of phase 4.
    hs = {"r": starts[7], "l": starts[3]}
    # The trial's heel strikes (s) of the strides the report compares.
    strikes = {
        side[0]: sorted(e["time"] for e in pat["events"] if e["side"] == side and e["kind"] == "heel_strike")
        for side in ("right", "left")
    }
    trial_hs = {k: v[0] for k, v in strikes.items()}
    trial_end = {k: v[1] for k, v in strikes.items()}
    cols, d = trial()
    s = np.linspace(0.0, 1.0, 101)

    def knots(joint, fit):
        i = names.index(joint)
        kt, kv = [0.0], [np.degrees(pat["initial"]["q"][7 + i])]
        where = {("start", 1): 0}
        for p, ph in enumerate(phases):
            if ph.get("mid"):
                kt.append(starts[p] + ph["mid"]["fraction"] * dur[p])
                kv.append(np.degrees(ph["mid"]["q"][7 + i]))
                where[("mid", p + 1)] = len(kt) - 1
            kt.append(ends[p])
            kv.append(np.degrees(ph["target"]["q"][7 + i]))
            where[("end", p + 1)] = len(kt) - 1
        for k in fit or []:
            for jj in k["joints"]:
                if jj["joint"] == joint and (k["knot"], k["phase"]) in where:
                    kv[where[(k["knot"], k["phase"])]] = jj["fitted_deg"]
        return np.array(kt), np.array(kv)

    def periodic(kt, kv, tt):
        return np.interp(np.mod(tt, period), kt, kv, period=period)

    plans = []  # per plan: its knot fit and its trajectory (read once)
    for dd in dirs:
        fit = json.load(open(f"{dd}/problem.json"))["knot_fit"]
        plans.append((fit, list(csv.DictReader(open(f"{dd}/trajectory.csv")))))
    rows = []
    for side in ("r", "l"):
        for base in JOINTS:
            joint = f"{base}_{side}"
            ts = trial_hs[side] + s * (trial_end[side] - trial_hs[side])
            oli = np.interp(ts, d[:, 0], smooth(d[:, cols.index(joint)]))
            tc = hs[side] + s * period  # cycle time from the pattern's heel strike
            r = lambda y: float(np.corrcoef(oli, y)[0, 1])
            kt, kv = knots(joint, None)
            out = {"joint": joint, "knots": r(periodic(kt, kv, tc))}
            rs, fits = [], []
            for fit, tr in plans:
                kt, kv = knots(joint, fit)
                fits.append(r(periodic(kt, kv, tc)))
                t = np.array([float(x["time"]) for x in tr])
                y = np.degrees([float(x[joint]) for x in tr])
                ph = np.array([int(x["phase"]) for x in tr])
                T = t[-1]
                h0 = t[np.argmax(ph == (8 if side == "r" else 4))]
                rs.append(r(np.interp(np.mod(h0 + s * T, T), t, y, period=T)))
            out["fitted"], out["plan"] = float(np.mean(fits)), float(np.mean(rs))
            rows.append(out)
    print(f"{'joint':18} {'knots':>6} {'fitted':>7} {'plan':>6}   (Pearson r against OLI; mean over {len(dirs)} plan(s))")
    for o in rows:
        print(f"{o['joint']:18} {o['knots']:6.3f} {o['fitted']:7.3f} {o['plan']:6.3f}")


if __name__ == "__main__":
    main(sys.argv[1:] or ["out/s01"])
