"""The right knee angle over one gait cycle for three statures (gaitopt Python package).

    make python && pip install target/wheels/gaitopt-*.whl   # once
    python examples/knee_three_heights.py [--out knee.png]

Each subject has a BMI of 23 kg/m²; the pattern is scaled to the stature with the Froude number kept. Prints
the peak knee flexion and the speed of each solve; with matplotlib installed, also plots the three curves.
"""

import argparse

import numpy as np

import gaitopt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="knee_three_heights.png", help="the plot (PNG)")
    ap.add_argument("--max-iter", type=int, default=None, help="iteration limit (default: the preset's)")
    args = ap.parse_args()
    curves = []
    for height in (1.60, 1.75, 1.90):
        subject = gaitopt.Subject(height=height, mass=round(23.0 * height**2, 1))
        sol = gaitopt.optimize(subject, max_iter=args.max_iter)
        knee = np.degrees(sol.q[:, 7 + sol.joint_names.index("knee_angle_r")])
        stride = 100.0 * sol.t / sol.t[-1]
        curves.append((subject, stride, knee))
        print(
            f"{subject.id:>18}: {sol.status}, {sol.iterations} iterations, speed {sol.summary['gait']['speed']:.3f} m/s, "
            f"peak knee flexion {-knee.min():.1f} deg"
        )
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no plot (pip install matplotlib)")
        return
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for subject, stride, knee in curves:
        ax.plot(stride, knee, label=f"{subject.height:.2f} m, {subject.mass:.1f} kg")
    ax.set_xlabel("gait cycle (%)")
    ax.set_ylabel("knee_angle_r (deg, negative = flexion)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
