"""Metrics of a closed-loop run, computed from its logged time series (numpy only)."""

from __future__ import annotations

from typing import Any

import numpy as np


def torque_error_eu(u: np.ndarray, u_rob: np.ndarray) -> float:
    """E_U of eq. 20: sum over the run of (U - U_Rob)^T (U - U_Rob) [N^2 m^2].

    Args:
        u: applied control torques U, one row per control step [N m].
        u_rob: torques that eq. 2 needs for the simulated motion, one row per step [N m].
    """
    diff = np.asarray(u) - np.asarray(u_rob)
    return float(np.sum(diff * diff))


def window_mask(t: np.ndarray, window: float | None) -> np.ndarray:
    """Samples of the last ``window`` seconds (all samples for None)."""
    if window is None or len(t) == 0:
        return np.ones(len(t), dtype=bool)
    return t >= t[-1] - window + 1e-12


def rms(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Per-column root mean square over the masked rows."""
    selected = np.asarray(values)[mask]
    return np.sqrt(np.mean(selected * selected, axis=0))


def settling_time(t: np.ndarray, error: np.ndarray, band: float = 0.02) -> float | None:
    """Time after which every joint's error stays within ``band`` of its initial error [s].

    A joint that starts on target (initial error below 1e-9) is given the band of the
    largest initial error. Returns None when some joint is still outside at the end.
    """
    error = np.abs(np.asarray(error))
    if len(t) == 0:
        return None
    outside = np.any(error > settling_band(error[0], band), axis=1)
    if outside[-1]:
        return None
    if not outside.any():
        return float(t[0])
    last_outside = int(np.flatnonzero(outside)[-1])
    return float(t[last_outside + 1])


def settling_band(initial_error: np.ndarray, band: float = 0.02) -> np.ndarray:
    """Per joint, the error it must stay within to count as settled [rad].

    ``band`` times the joint's initial error; a joint that starts on target (below 1e-9)
    gets ``band`` times the largest initial error of its run.

    Args:
        initial_error: |phi| at the start, (..., d) [rad].
        band: the share of the initial error.
    """
    initial = np.abs(np.asarray(initial_error))
    scale = np.where(initial > 1e-9, initial, initial.max(axis=-1, keepdims=True))
    return band * np.maximum(scale, 1e-12)


def scalar_metrics(summary: dict[str, Any]) -> dict[str, Any]:
    """One number per metric from a run summary (table rows, CSV rows, sweeps).

    Args:
        summary: a run's summary (:meth:`rnc.rollout.Rollout.summary` or a batch member's).
    """
    return {
        "diverged": summary["diverged"], "stop_reason": summary["stop_reason"],
        "max_final_error_rad": max(summary.get("final_error_rad") or [np.inf]),
        "rms_error_rad": float(np.linalg.norm(summary.get("rms_error_rad") or [])),
        "rms_error_last_second_rad": float(np.linalg.norm(
            summary.get("rms_error_last_second_rad") or [])),
        "settling_time_s": summary.get("settling_time_s"),
        "effort_rms_N_m": summary.get("effort_rms_N_m"),
        "E_U": summary.get("E_U"),
    }


def increases(values: np.ndarray) -> int:
    """How many consecutive pairs increase (V_{k+1} > V_k), ignoring NaN."""
    values = np.asarray(values)
    if len(values) < 2:
        return 0
    return int(np.count_nonzero(np.diff(values) > 0.0))
