"""The measurement behind the README's "Where the law is stable": several ``rnc stability`` maps.

    python scripts/stability_maps.py [--out stability_maps] [--workers 2] [--only NAME ...]

Each map is written to OUT/NAME (stability.json, .csv, .png, as ``rnc stability``); one
markdown row per map is printed: the agreement outside the marginal band, the marginal
points, the confusion of predicted and measured classes, the bursts' agreement (the
extended model's period-2 mode against the runs' chatter) and the wall time.
``--model design`` maps with the gain design's model instead (the README's earlier table).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from rnc.studies.stability import AxisRange, StabilityStudy, run_stability
from rnc.urdf.catalog import load_robot

#: name: (robot, axes, study options).
MAPS = {
    "table1_dt_tau": ("table1", ("dt", "u_dot_time_constant"), {}),
    "ur5_gain_inertia": ("ur5", ("gain_scale", "inertia_scale"), {}),
    "table1_dt_tau_step": ("table1", ("dt", "u_dot_time_constant"), {"reference": "step"}),
    "table1_dt_tau_step_10s": ("table1", ("dt", "u_dot_time_constant"),
                               {"reference": "step", "duration": 10.0}),
    "table1_dt_tau_limits": ("table1", ("dt", "u_dot_time_constant"),
                             {"effort_limit_scale": 1.0}),
    "table1_dt_tau_undamped": ("table1", ("dt", "u_dot_time_constant"),
                               {"neural_overrides": {"damping": 0.0}}),
    "ur5_paper_gain_inertia": ("ur5", ("gain_scale", "inertia_scale"), {"gains": "paper"}),
    # The condition axes, seen by the extended model only.
    "table1_delay_gain": ("table1", ("delay", "gain_scale"), {}),
    # Slow growth needs time to reach the divergence bounds: the same maps over 10 s.
    "table1_delay_gain_10s": ("table1", ("delay", "gain_scale"), {"duration": 10.0}),
    "table1_dt_velocity_filter": ("table1", ("dt", "velocity_time_constant"), {}),
    "table1_dt_velocity_filter_10s": ("table1", ("dt", "velocity_time_constant"),
                                      {"duration": 10.0}),
    "table1_encoder_velocity_filter": ("table1", ("encoder_counts", "velocity_time_constant"),
                                       {}),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("stability_maps"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--only", nargs="+", choices=list(MAPS))
    parser.add_argument("--model", choices=["extended", "design"], default="extended")
    args = parser.parse_args()
    print("| map | agreement | marginal (measured) | stable: conv/not/div | "
          "unstable: conv/not/div | bursts | wall [s] |")
    print("|---|---|---|---|---|---|---|")
    for name in args.only or MAPS:
        robot_name, axes, options = MAPS[name]
        robot = load_robot(robot_name)
        study = StabilityStudy(axes=(AxisRange.default(axes[0]), AxisRange.default(axes[1])),
                               model=args.model, **options)  # type: ignore[arg-type]
        start = time.perf_counter()
        result = run_stability(robot, study, workers=args.workers)
        wall = time.perf_counter() - start
        result.save(args.out / name)
        a = result.agreement()
        c = a["confusion"]
        marginal = ", ".join(f"{n} {s}" for s, n in a["marginal_measured"].items() if n)
        rate = "-" if a["rate"] is None else f"{a['rate']:.0%} ({a['agree']}/{a['judged']})"
        print(f"| {name} | {rate} | {a['marginal']} ({marginal or '-'}) | "
              + "/".join(str(c[f"stable/{m}"]) for m in ("converged", "not_converged",
                                                          "diverged"))
              + " | " + "/".join(str(c[f"unstable/{m}"]) for m in (
                  "converged", "not_converged", "diverged"))
              + f" | {_bursts(a['burst'])} | {wall:.0f} |", flush=True)


def _bursts(b: dict) -> str:
    """The bursts' agreement and (predicted burst, measured burst) counts."""
    if not b["judged"]:
        return "-"
    c = b["confusion"]
    return (f"{b['rate']:.0%} ({b['agree']}/{b['judged']}; burst/burst {c['burst/burst']}, "
            f"none/burst {c['none/burst']}, burst/none {c['burst/none']})")


if __name__ == "__main__":
    main()
