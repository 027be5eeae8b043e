#!/usr/bin/env python3
"""How well the model-free identification behind ``--gains auto`` reads an arm.

``python scripts/identification_study.py [--seeds 8] [--repeats 8,16,32] [--gravity]
[--json out.json]``

Six measurements, each through the public API (``rnc.design.identification``), each
compared with Pinocchio's model of the same arm (which the identification never reads):

1. **Ideal world** (table1, UR5, Panda at their default start): M's relative error
   (Frobenius norm; the largest diagonal error), G's largest error [N m], the control
   periods the identification took.
2. **Under torque noise** of the arm survey (5 rad/s^2 times each joint's M_jj, as
   ``scripts/arm_survey.py`` runs it), over ``--seeds`` noise seeds and each number of
   ``--repeats``: the smallest and largest eigenvalue of M_estimate^-1 M_true over the
   seeds. The gain design checks true inertias 1/4 to 32 times its estimate, so an
   eigenvalue outside that range is an estimate the design does not cover.
3. **Under friction** (the files' own and the industrial preset): TALOS's left arm under
   its URDF's 1 N m Coulomb friction (G's largest error, the periods taken) and SO-101's
   wrist_roll under the industrial preset (the estimate of M_jj over the true one).
4. **Over the move**: how much Panda's true inertia changes shape between its start and
   11 poses along the default move (generalised eigenvalues of M(q) against M(q0)), the
   range the design's check of 1/4 to 32 is sized for.
5. **Coarse encoders**: the periods (and seconds) the identification takes on table1 under
   the ``collaborative`` preset (a period's delay, a 100 Hz drive, friction, velocity by
   difference) with its 2^18 counts a turn and with 2^14 and 2^12.
6. **G on every catalog arm** (``--gravity``), at its default start and target, under
   ``ideal``, ``urdf`` and ``industrial``: G's largest error as a share of its joint's
   effort limit, read as -M a_0 from the pulses alone (``hold_tries=0``) and held
   (:func:`~rnc.design.identification.holding_torque`, the default), with the poses the
   drives cannot hold (|G| past 90 % of a limit) counted apart; and the same two on
   table1 and UR5 at their start under an actuation delay of 0 to 16 periods.

Prints one table per measurement.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from rnc import load_robot
from rnc.design.identification import identify_inertia
from rnc.sim.conditions import CONDITIONS
from rnc.sim.disturbances import TorqueNoise
from rnc.sim.plant import Plant, PlantConfig
from rnc.studies.poses import default_q0, default_qref
from rnc.urdf.catalog import ROBOTS, example_robot_data_share
from rnc.urdf.robot import Robot


def ideal(name: str) -> dict:
    robot = load_robot(name)
    q0 = default_q0(robot)
    estimate = identify_inertia(Plant(robot, q0=q0))
    true = robot.mass_matrix(q0)
    return {"arm": name,
            "M_rel_error": float(np.linalg.norm(estimate.inertia - true) / np.linalg.norm(true)),
            "M_diag_rel_error": float(np.abs(np.diag(estimate.inertia) / np.diag(true) - 1).max()),
            "G_error_N_m": float(np.abs(estimate.gravity - robot.gravity_torque(q0)).max()),
            "periods": estimate.steps}


def noisy(name: str, seeds: int, repeats: int) -> dict:
    robot = load_robot(name)
    q0 = default_q0(robot)
    true = robot.mass_matrix(q0)
    amplitude = tuple(5.0 * np.diag(true))
    ratios = []
    for seed in range(seeds):
        config = PlantConfig(noise=TorqueNoise(amplitude, seed=seed))
        estimate = identify_inertia(Plant(robot, config, q0=q0), repeats=repeats)
        ratios.append(np.linalg.eigvals(np.linalg.solve(estimate.inertia, true)).real)
    return {"arm": name, "repeats": repeats, "seeds": seeds,
            "smallest": float(min(r.min() for r in ratios)),
            "largest": float(max(r.max() for r in ratios))}


def with_friction() -> list[dict]:
    talos = load_robot("talos_left_arm")
    q0 = default_q0(talos)
    estimate = identify_inertia(Plant(talos, PlantConfig(conditions=CONDITIONS["urdf"]), q0=q0))
    rows = [{"arm": "talos_left_arm", "conditions": "urdf",
             "G_error_N_m": float(np.abs(estimate.gravity - talos.gravity_torque(q0)).max()),
             "periods": estimate.steps}]
    so101 = Robot.from_urdf(example_robot_data_share() / "example-robot-data" / "robots"
                            / "so_arm_description" / "urdf" / "so101.urdf")
    q0 = default_q0(so101)
    estimate = identify_inertia(Plant(so101, PlantConfig(conditions=CONDITIONS["industrial"]),
                                      q0=q0))
    j = so101.joint_names.index("wrist_roll")
    rows.append({"arm": "so101 wrist_roll", "conditions": "industrial",
                 "M_jj_estimate_over_true": float(estimate.inertia[j, j]
                                                  / so101.mass_matrix(q0)[j, j]),
                 "periods": estimate.steps})
    return rows


def over_the_move(name: str) -> dict:
    robot = load_robot(name)
    q0 = default_q0(robot)
    q_ref = default_qref(robot, q0)
    start = robot.mass_matrix(q0)
    values = np.concatenate([
        np.linalg.eigvals(np.linalg.solve(start, robot.mass_matrix(q0 + s * (q_ref - q0)))).real
        for s in np.linspace(0.0, 1.0, 11)])
    return {"arm": name, "largest_joint_move_rad": float(np.abs(q_ref - q0).max()),
            "smallest": float(values.min()), "largest": float(values.max())}


def coarse(counts: float) -> dict:
    robot = load_robot("table1")
    conditions = replace(CONDITIONS["collaborative"], encoder_counts=counts)
    start = time.perf_counter()
    estimate = identify_inertia(Plant(robot, PlantConfig(conditions=conditions),
                                      q0=default_q0(robot)))
    return {"counts": counts, "periods": estimate.steps,
            "seconds": time.perf_counter() - start}


def gravity_errors(name: str, conditions: str) -> list[dict]:
    """G's largest error over the joints, a share of each limit, at the start and target."""
    robot = load_robot(name)
    q0 = default_q0(robot)
    limits = robot.effort_limits
    limited = np.isfinite(limits) & (limits > 0)  # the joints a share is taken of
    rows = []
    for pose, q in (("start", q0), ("target", default_qref(robot, q0))):
        true = robot.gravity_torque(q)
        row = {"arm": name, "conditions": conditions, "pose": pose,
               "holdable": bool(np.all(np.abs(true[limited]) <= 0.9 * limits[limited]))}
        for label, tries in (("first_guess", 0), ("held", None)):
            options = {} if tries is None else {"hold_tries": tries}
            plant = Plant(robot, PlantConfig(conditions=CONDITIONS[conditions]), q0=q)
            estimate = identify_inertia(plant, **options)
            error = np.abs(estimate.gravity - true)[limited] / limits[limited]
            row[label] = float(error.max(initial=0.0))
        rows.append(row)
    return rows


def gravity_table(rows: list[dict]) -> None:
    """Per preset: the worst error over the holdable poses, first guess and held."""
    print("G's largest error / effort limit over every catalog arm's start and target "
          "(holdable poses; first guess -M a_0 -> held):")
    for conditions in ("ideal", "urdf", "industrial"):
        chosen = [r for r in rows if r["conditions"] == conditions and r["holdable"]]
        if not chosen:
            continue
        worst = max(chosen, key=lambda r: r["held"])
        print(f"  {conditions:10s} {len(chosen)} poses: first guess up to "
              f"{max(r['first_guess'] for r in chosen):.3f}, held up to {worst['held']:.3f} "
              f"({worst['arm']} {worst['pose']}); held > 0.05 on "
              f"{sum(r['held'] > 0.05 for r in chosen)}, first guess > 0.05 on "
              f"{sum(r['first_guess'] > 0.05 for r in chosen)}")


def gravity_under_delay(name: str, delays: tuple[int, ...] = (0, 2, 6, 10, 16)) -> list[dict]:
    """G's largest error / limit at the start, first guess and held, per delay [periods]."""
    robot = load_robot(name)
    q0 = default_q0(robot)
    true, limits = robot.gravity_torque(q0), robot.effort_limits
    rows = []
    for delay in delays:
        config = PlantConfig(conditions=replace(CONDITIONS["ideal"], delay=delay))
        row: dict = {"arm": name, "delay": delay}
        for label, options in (("first_guess", {"hold_tries": 0}), ("held", {})):
            estimate = identify_inertia(Plant(robot, config, q0=q0), **options)
            row[label] = float((np.abs(estimate.gravity - true) / limits).max())
        rows.append(row)
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=8, help="noise seeds (default: 8)")
    parser.add_argument("--repeats", default="8,16,32",
                        help="repeats to compare under noise (default: 8,16,32; rnc's is 16)")
    parser.add_argument("--json", type=Path, help="write every row here too")
    parser.add_argument("--gravity", action="store_true",
                        help="also measurement 6, G on every catalog arm (a few minutes)")
    args = parser.parse_args()
    result: dict = {"ideal": [ideal(name) for name in ("table1", "ur5", "panda")]}
    print("ideal world: arm, M rel. error (Frobenius), largest diagonal error, "
          "G error [N m], periods")
    for row in result["ideal"]:
        print(f"  {row['arm']:8s} {row['M_rel_error']:.2e}  {row['M_diag_rel_error']:.2e}  "
              f"{row['G_error_N_m']:.2e}  {row['periods']}")
    repeats = [int(r) for r in args.repeats.split(",")]
    result["noise"] = [noisy(name, args.seeds, r) for name in ("ur5", "panda") for r in repeats]
    print(f"torque noise 5 rad/s^2 x M_jj, {args.seeds} seeds: arm, repeats, eigenvalues "
          "of M_est^-1 M_true (smallest, largest over the seeds; the design covers 1/4-32)")
    for row in result["noise"]:
        print(f"  {row['arm']:8s} {row['repeats']:3d}  {row['smallest']:.3f}  "
              f"{row['largest']:.3f}")
    result["friction"] = with_friction()
    print("friction:")
    for row in result["friction"]:
        shown = ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}"
                          for k, v in row.items() if k != "arm")
        print(f"  {row['arm']}: {shown}")
    result["move"] = over_the_move("panda")
    move = result["move"]
    print(f"over the default move (each joint up to {move['largest_joint_move_rad']:.2f} rad): "
          f"{move['arm']}'s M(q) against M(q0), generalised eigenvalues "
          f"{move['smallest']:.2f} to {move['largest']:.2f}")
    result["coarse"] = [coarse(2.0 ** bits) for bits in (18, 14, 12)]
    print("table1 under collaborative: counts a turn, periods, seconds")
    for row in result["coarse"]:
        print(f"  2^{int(np.log2(row['counts']))}  {row['periods']}  {row['seconds']:.1f}")
    if args.gravity:
        result["gravity"] = [row for name in ROBOTS
                             for conditions in ("ideal", "urdf", "industrial")
                             for row in gravity_errors(name, conditions)]
        gravity_table(result["gravity"])
        result["delay"] = [row for name in ("table1", "ur5") for row in gravity_under_delay(name)]
        print("G's largest error / effort limit at the start under a delay: arm, periods, "
              "first guess, held")
        for row in result["delay"]:
            print(f"  {row['arm']:8s} {row['delay']:3d}  {row['first_guess']:.4f}  "
                  f"{row['held']:.4f}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
