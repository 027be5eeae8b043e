#!/usr/bin/env python3
"""Run the neural controller with default settings on every arm of the catalog.

For each arm: its default poses (the catalog's for table1, the paper's; else q0 = neutral inside
the limits, q_ref = q0 + 0.5 rad alternating), 10 s at
1 kHz, gains ``auto`` (model-free identification), without noise and with noise scaled to
the arm (amplitude 5 rad/s^2 times each joint's inertia M_jj at q0: the noise alone would
accelerate a joint by at most 5 rad/s^2); and a quintic move (2 s) without noise. Prints one
line per run and, with --json, one JSON object per line. This is the measurement behind the
README's table of arms.

    python scripts/arm_survey.py [--robots ur5 panda] [--gains auto|model|paper]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from rnc.catalog import ROBOTS, load_robot
from rnc.runs import RunSpec, default_q0, execute


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS))
    parser.add_argument("--gains", default="auto")
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    for name in args.robots:
        robot = load_robot(name)
        noise = tuple(5.0 * np.diag(robot.mass_matrix(default_q0(robot))))
        cases = {"step": RunSpec(gains=args.gains, duration=args.duration),
                 "step+noise": RunSpec(gains=args.gains, duration=args.duration, noise=noise),
                 "quintic": RunSpec(gains=args.gains, duration=args.duration,
                                    reference="quintic")}
        for case, spec in cases.items():
            s = execute(robot, spec).summary
            row = {"robot": name, "case": case, "dof": robot.nv, "diverged": s["diverged"],
                   "stop_reason": s["stop_reason"],
                   "max_final_error_rad": max(s["final_error_rad"]),
                   "rms_error_rad": float(np.linalg.norm(s["rms_error_rad"])),
                   "settling_time_s": s["settling_time_s"],
                   "max_abs_U_N_m": max(s["max_abs_U"]),
                   "bandwidth": s["gains"]["bandwidth_rad_s"], "beta": s["gains"]["beta"],
                   "stable_prediction": s["gains"]["stable"],
                   "spectral_radius": s["gains"]["spectral_radius"]}
            if args.json:
                print(json.dumps(row), flush=True)
            else:
                print(f"{name:15s} {case:11s} d={robot.nv} diverged={row['diverged']!s:5s} "
                      f"final={row['max_final_error_rad']:.2e} rms={row['rms_error_rad']:.2e} "
                      f"settling={row['settling_time_s']} max|U|={row['max_abs_U_N_m']:.3g} "
                      f"p={row['bandwidth']} "
                      f"beta={row['beta']} predicted_stable={row['stable_prediction']} "
                      f"{row['stop_reason'] or ''}", flush=True)


if __name__ == "__main__":
    main()
