"""Every URDF example-robot-data installs, through ``rnc run --urdf FILE`` with no flags.

Each file either runs (a short run; exit 0 or 3, 3 being "not converged in so short a
run") or is refused with exit 2 and its reason (no actuated joint, physically
impossible inertials, a mesh outside the package...). The script fails if any file ends
otherwise (an internal error, a crash), or if a fixed-base serial arm of the catalog's
kind is refused (Kinova's arm and the continuous double pendulum among them: continuous
joints run).

    python scripts/erd_urdfs.py [--duration 0.3] [--markdown]

At the end it says how many run; ``--markdown`` also prints the README's table of the
refused files.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import tempfile
import time
from pathlib import Path

from rnc.cli import main
from rnc.urdf.packages import example_robot_data_share

#: Files that are fixed-base serial arms and must run without flags.
ARMS = ("double_pendulum_description/urdf/double_pendulum.urdf",
        "asr_twodof_description/urdf/TwoDofs.urdf",
        "finger_edu_description/robots/finger_edu.urdf",
        "ur_description/urdf/ur3_robot.urdf", "ur_description/urdf/ur5_robot.urdf",
        "ur_description/urdf/ur10_robot.urdf", "ur_description/urdf/ur5_gripper.urdf",
        "panda_description/urdf/panda.urdf", "xarm_description/urdf/xarm7.urdf",
        "z1_description/urdf/z1.urdf", "talos_data/robots/talos_left_arm.urdf",
        "so_arm_description/urdf/so101.urdf", "kinova_description/robots/kinova.urdf",
        "double_pendulum_description/urdf/double_pendulum_continuous.urdf")


def run(path: Path, duration: float) -> tuple[int, str]:
    with tempfile.TemporaryDirectory() as out:
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            status = main(["run", "--urdf", str(path), "--duration", str(duration),
                           "--out", out, "--no-figures", "--quiet"])
    text = err.getvalue().replace(str(path), "FILE")
    start = text.find("error:")
    # the error line and its first listed problem, if any
    return status, " ".join(text[start:].split("\n")[:2]) if start >= 0 else ""


def main_script() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=0.3)
    parser.add_argument("--markdown", action="store_true",
                        help="also print the table of refused files the README holds")
    args = parser.parse_args()
    root = example_robot_data_share() / "example-robot-data" / "robots"
    bad, ran, refused = 0, 0, []
    for path in sorted(root.rglob("*.urdf")):
        name = str(path.relative_to(root))
        start = time.perf_counter()
        status, error = run(path, args.duration)
        seconds = time.perf_counter() - start
        verdict = {0: "ran", 3: "ran", 2: "refused"}.get(status, "FAILED")
        ran += verdict == "ran"
        if verdict == "refused":
            refused.append((name, error))
        if verdict == "FAILED" or (name in ARMS and verdict != "ran"):
            verdict, bad = verdict + " (must run)" if name in ARMS else verdict, bad + 1
        print(f"{verdict:18s} {status} {seconds:5.1f} s  {name}  {error[:160]}")
    total = ran + len(refused) + bad
    print(f"{ran} of {total} run, {len(refused)} refused")
    if args.markdown:
        print("\n| file | why it is refused |\n| --- | --- |")
        for name, error in refused:
            print(f"| `{name}` | {_reason(error)} |")
    print(f"{bad} file(s) ended wrongly")
    return 1 if bad else 0


def _reason(error: str) -> str:
    """The first problem of an error line, for a table: what is wrong, not the fix."""
    text = error.removeprefix("error: FILE: ")
    if " the first: " in text:
        text = text.split(" the first: ", 1)[1]
    text = text.split("; ", 1)[0].strip()
    text = text if len(text) <= 150 else text[:149] + "..."
    return text.replace("FILE: ", "").replace("|", "\\|")


if __name__ == "__main__":
    sys.exit(main_script())
