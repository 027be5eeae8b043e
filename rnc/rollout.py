"""Rollout: the logged time series of one closed-loop run, with its metrics."""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import metrics
from ._io import write_npz
from .exceptions import RunFileError

_ARRAYS = ("t", "q", "v", "a", "u", "u_nc", "disturbance", "lyapunov", "q_ref", "v_ref",
           "a_ref", "u_rob", "tau_ref")


@dataclass(frozen=True)
class Rollout:
    """Time series of a run, one row per control step, and metric methods.

    Attributes:
        t: control step times [s].
        q: measured joint positions [rad].
        v: measured joint velocities [rad/s].
        a: joint accelerations the plant computed at each step's start [rad/s^2].
        u: torques the controller applied, U [N m].
        u_nc: the controller's model-compensating part, U_NC for the neural one [N m].
        disturbance: noise torque the plant added to U [N m] (Delta = -disturbance in eq. 2).
        lyapunov: the controller's Lyapunov value V (eq. 9), NaN where it has none.
        q_ref: reference positions [rad].
        v_ref: reference velocities [rad/s].
        a_ref: reference accelerations [rad/s^2].
        u_rob: U_Rob of eq. 20: RNEA(q, v, a) - disturbance on the simulated state, i.e.
            the actuator torque that eq. 2 needs for the simulated motion [N m].
        tau_ref: the model's torque along the reference, RNEA(q_ref, v_ref, a_ref), with the
            payload in force at each step [N m].
        joint_names: names of the joints, in column order.
        dt: control period [s].
        diverged: the run diverged and stopped early (see ``stop_reason``).
        interrupted: the run was interrupted (Ctrl-C, SIGTERM) and stopped early.
        stop_reason: why it stopped early, or None.
        robot: how to load the robot again (:meth:`Robot.description`), for replays.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    u: np.ndarray
    u_nc: np.ndarray
    disturbance: np.ndarray
    lyapunov: np.ndarray
    q_ref: np.ndarray
    v_ref: np.ndarray
    a_ref: np.ndarray
    u_rob: np.ndarray
    tau_ref: np.ndarray
    joint_names: tuple[str, ...]
    dt: float
    diverged: bool = False
    interrupted: bool = False
    stop_reason: str | None = None
    robot: dict[str, Any] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Time of the last logged step [s]."""
        return float(self.t[-1]) if len(self.t) else 0.0

    @property
    def status(self) -> str:
        """``completed``, ``diverged`` or ``interrupted``."""
        return "diverged" if self.diverged else "interrupted" if self.interrupted else \
            "completed"

    @property
    def error(self) -> np.ndarray:
        """Tracking error phi = q - q_ref [rad]."""
        return self.q - self.q_ref

    def e_u(self) -> float:
        """E_U of eq. 20 [N^2 m^2].

        Compares U with U_Rob, the torque eq. 2 needs for the motion the plant simulated.
        With ABA in the plant and RNEA here, both on the same model, state and acceleration,
        it measures the round-off of that round trip, not the controller's quality.
        """
        return metrics.torque_error_eu(self.u, self.u_rob)

    def final_error(self) -> np.ndarray:
        """|phi| at the last step, per joint [rad]."""
        return np.abs(self.error[-1])

    def rms_error(self, window: float | None = None) -> np.ndarray:
        """RMS of phi per joint over the last ``window`` seconds (all for None) [rad]."""
        return metrics.rms(self.error, metrics.window_mask(self.t, window))

    def settling_time(self, band: float = 0.02) -> float | None:
        """Time after which every joint stays within ``band`` of its initial error [s]."""
        return metrics.settling_time(self.t, self.error, band)

    def mean_torque(self, window: float | None = 1.0) -> np.ndarray:
        """Mean of U over the last ``window`` seconds [N m]."""
        return np.mean(self.u[metrics.window_mask(self.t, window)], axis=0)

    def feedforward_error(self, window: float | None = 1.0) -> np.ndarray:
        """RMS of U_NC - RNEA(q_ref, v_ref, a_ref) over the last ``window`` seconds [N m]."""
        return metrics.rms(self.u_nc - self.tau_ref, metrics.window_mask(self.t, window))

    def torque_comparison(self, window: float | None = 1.0) -> dict[str, dict[str, list[float]]]:
        """Per-joint RMS gaps between the controller's torques and the model's [N m].

        ``rnea_realised`` is RNEA(q, v, a) of the simulated motion (the torque the actuators
        delivered, noise included); ``rnea_reference`` is RNEA(q_ref, v_ref, a_ref). Each gap
        is given over the whole run (``all``) and over the last ``window`` seconds (``last``).
        """
        realised = self.u_rob + self.disturbance
        pairs = {"U_NC_vs_rnea_realised": self.u_nc - realised,
                 "U_NC_vs_rnea_reference": self.u_nc - self.tau_ref,
                 "U_vs_rnea_reference": self.u - self.tau_ref}
        everything = metrics.window_mask(self.t, None)
        last = metrics.window_mask(self.t, window)
        return {name: {"all": metrics.rms(gap, everything).tolist(),
                       "last": metrics.rms(gap, last).tolist()} for name, gap in pairs.items()}

    def lyapunov_increases(self) -> int:
        """Steps at which V rose (V_{k+1} > V_k); eq. 14 promises none in continuous time."""
        return metrics.increases(self.lyapunov)

    def summary(self) -> dict[str, Any]:
        """The run's metrics as plain JSON-ready values."""
        increases = self.lyapunov_increases()
        settling = self.settling_time()
        if len(self.t) == 0:
            return {"status": self.status, "partial": True, "diverged": self.diverged,
                    "stop_reason": self.stop_reason, "steps": 0}
        return {
            "status": self.status,
            "partial": self.status != "completed",
            "diverged": self.diverged,
            "stop_reason": self.stop_reason,
            "duration_s": self.duration,
            "steps": len(self.t),
            "final_error_rad": self.final_error().tolist(),
            "rms_error_rad": self.rms_error().tolist(),
            "rms_error_last_second_rad": self.rms_error(1.0).tolist(),
            "settling_time_s": settling,
            "E_U": self.e_u(),
            "final_U": self.u[-1].tolist(),
            "effort_rms_N_m": float(np.sqrt(np.mean(np.sum(self.u * self.u, axis=1)))),
            "max_abs_U": np.abs(self.u).max(axis=0).tolist(),
            "mean_U_last_second": self.mean_torque(1.0).tolist(),
            "final_U_NC": self.u_nc[-1].tolist(),
            "final_tau_ref": self.tau_ref[-1].tolist(),
            "U_NC_vs_reference_torque_rms_last_second": self.feedforward_error(1.0).tolist(),
            "lyapunov_initial": _finite_or_none(self.lyapunov[0]),
            "lyapunov_final": _finite_or_none(self.lyapunov[-1]),
            "lyapunov_increases": increases,
            "lyapunov_increase_fraction": increases / max(len(self.t) - 1, 1),
        }

    def save(self, path: str | Path) -> Path:
        """Write the time series and metadata to an ``.npz``, atomically."""
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        arrays["joint_names"] = np.array(self.joint_names)
        arrays["dt"] = np.array(self.dt)
        arrays["diverged"] = np.array(self.diverged)
        arrays["interrupted"] = np.array(self.interrupted)
        arrays["stop_reason"] = np.array(self.stop_reason or "")
        arrays["robot_json"] = np.array(json.dumps(self.robot))
        return write_npz(path, arrays)

    @classmethod
    def load(cls, path: str | Path) -> Rollout:
        """Read a rollout written by :meth:`save`.

        Raises:
            RunFileError: no such file, or not a run file rnc wrote.
        """
        path = Path(path)
        if not path.is_file():
            raise RunFileError(f"no such run file: {path}")
        try:
            return cls._read(path)
        except (OSError, ValueError, KeyError, zipfile.BadZipFile) as error:
            raise RunFileError(f"{path}: not a run file written by rnc ({error})") from error

    @classmethod
    def _read(cls, path: Path) -> Rollout:
        with np.load(path, allow_pickle=False) as data:
            kwargs: dict[str, Any] = {name: data[name] for name in _ARRAYS}
            kwargs["joint_names"] = tuple(str(s) for s in data["joint_names"])
            kwargs["dt"] = float(data["dt"])
            kwargs["diverged"] = bool(data["diverged"])
            kwargs["interrupted"] = bool(data["interrupted"]) if "interrupted" in data else False
            kwargs["stop_reason"] = str(data["stop_reason"]) or None
            if "robot_json" in data:
                kwargs["robot"] = json.loads(str(data["robot_json"]))
        return cls(**kwargs)


def _finite_or_none(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


