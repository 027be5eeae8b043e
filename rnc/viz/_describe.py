"""What a run was and how it ended, as short labelled facts with units.

Shared by the replay's caption and the notebook's tables, so that both say the same. The
run's own record (:attr:`rnc.sim.rollout.Rollout.about`) may come from a file someone sent:
every value is only formatted (the callers escape it), and one that is not what rnc
writes is shown as it is rather than refused.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict
from typing import Any

import numpy as np

from ..sim.metrics import breach_text
from ..sim.rollout import Rollout

#: Units of the world's conditions (:class:`rnc.sim.conditions.Conditions`), for captions;
#: a field not listed is shown without one.
CONDITION_UNITS = {"viscous": "N m s/rad", "coulomb": "N m", "armature": "kg m^2",
                   "delay": "periods", "torque_bandwidth": "Hz", "encoder_counts": "counts/turn",
                   "velocity_time_constant": "s", "q_noise": "rad", "v_noise": "rad/s",
                   "sensor_delay": "periods"}


def number(value: Any, unit: str = "", fmt: str = "{:.3g}") -> str:
    """A number (or one per joint) with its unit; anything else as text."""
    try:
        if isinstance(value, (list, tuple)):
            text = "(" + ", ".join(fmt.format(float(v)) for v in value) + ")"
        else:
            text = fmt.format(float(value))
    except (TypeError, ValueError):
        text = str(value)
    return f"{text} {unit}".rstrip()


def _nonzero(value: Any) -> bool:
    try:
        return bool(np.any(np.asarray(value, dtype=float) != 0.0))
    except (TypeError, ValueError):
        return value is not None


def gains(about: dict[str, Any]) -> str | None:
    """The gains: the design's name, how it was made and its bandwidth p, or None."""
    if "gains" not in about:
        return None
    text = str(about["gains"])
    source = about.get("gains_source")
    if source and str(source) != text:
        text += f": {source}"
    if about.get("bandwidth_rad_s") is not None:
        text += f", p = {number(about['bandwidth_rad_s'], 'rad/s')}"
    return text


def disturbances(about: dict[str, Any]) -> list[str]:
    """The torque noise and the payload changes of a run, each as text."""
    found = []
    if _nonzero(about.get("noise", 0.0)):
        found.append(f"noise A_WN {number(about['noise'], 'N m')}")
    loads = about.get("loads")
    for load in loads if isinstance(loads, list) else []:
        if isinstance(load, dict):
            found.append(f"load {load.get('link')} -> {number(load.get('mass'), 'kg')} at "
                         f"{number(load.get('time'), 's')}")
    return found


def conditions(about: dict[str, Any]) -> list[str]:
    """The conditions that are not the defaults (ideal but the URDF's friction), as text.

    The actuators too: ``effort limits none`` (no saturation) or a scale other than 1.
    """
    from ..sim.conditions import Conditions

    found = []
    scale = about.get("effort_limit_scale", 1.0)
    if scale is None:
        found.append("effort limits none (ideal actuators)")
    elif scale != 1.0:
        found.append(f"effort limits x{number(scale)}")
    given = about.get("conditions")
    if isinstance(given, dict):
        defaults = asdict(Conditions())
        for name, value in given.items():
            if name == "seed" or (name in defaults and _same(value, defaults[name])):
                continue
            unit = CONDITION_UNITS.get(name, "")
            found.append(f"{name} {value}" if isinstance(value, str)
                         else f"{name} {number(value, unit)}")
    return found


def _same(value: Any, default: Any) -> bool:
    if isinstance(default, (tuple, list)):
        default = list(default)
    try:
        return bool(value == default or np.array_equal(np.asarray(value, dtype=float),
                                                       np.asarray(default, dtype=float)))
    except (TypeError, ValueError):
        return False


def run_facts(rollout: Rollout, robot: str | None = None, joints: int | None = None
              ) -> list[tuple[str, str]]:
    """(label, value) of what the run was: robot, controller, gains, reference, conditions.

    Args:
        rollout: the run.
        robot: the arm's name (default: the rollout's description's).
        joints: its joints (default: the rollout's).
    """
    about = rollout.about if isinstance(rollout.about, dict) else {}
    name = robot or str(rollout.robot.get("name") or "") or "?"
    count = len(rollout.joint_names) if joints is None else joints
    facts = [("robot", f"{name} ({count} joints)")]
    if "controller" in about:
        facts.append(("controller", str(about["controller"])))
    text = gains(about)
    if text:
        facts.append(("gains", text))
    if "reference" in about:
        move = about.get("move_time_s")
        facts.append(("reference", str(about["reference"])
                      + ("" if move is None else f", move {number(move, 's')}")))
    found = disturbances(about)
    if found:
        facts.append(("disturbances", "; ".join(found)))
    found = conditions(about)
    if found:
        facts.append(("conditions", "; ".join(found)))
    return facts


def outcome_facts(rollout: Rollout) -> list[tuple[str, str]]:
    """(label, value) of how the run went: t_f, status, final error, settling."""
    status = rollout.status + (f": {rollout.stop_reason}" if rollout.stop_reason else "")
    breach = breach_text(rollout.breaches()) if len(rollout.t) else None
    if breach:  # why a run that reached its goal is not converged, as its summary line says
        status += f" (past a limit: {breach})"
    facts = [("t_f", f"{rollout.duration:g} s, dt {rollout.dt:g} s"), ("status", status)]
    if len(rollout.t):
        facts.append(("final error",
                      f"{rollout.final_error().max():.2e} rad (max over joints)"))
        settling = rollout.settling_time()
        facts.append(("settling", "never" if settling is None else f"{settling:.2f} s"))
    return facts


def joined(facts: Sequence[tuple[str, str]]) -> str:
    """Facts as one line, ``label value`` parts apart."""
    return " · ".join(f"{label} {value}" for label, value in facts)
