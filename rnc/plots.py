"""Figures of a rollout (matplotlib, imported only when a figure is drawn)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .rollout import Rollout

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: Most points drawn per line: more are invisible at figure resolution and slow to draw.
MAX_POINTS = 2500


def _every(n: int) -> slice:
    return slice(None, None, max(1, -(-n // MAX_POINTS)))


def plot_rollout(rollout: Rollout, title: str = "") -> Figure:
    """The analogue of the paper's Figs. 5-7, plus V(t).

    Panels: joint angles with the reference; torques U (solid), U_NC (dashed) and the
    model's torque along the reference RNEA(q_ref, v_ref, a_ref) (dotted); the gap
    U_NC - RNEA(ref) per joint; the Lyapunov value V of eq. 9 on a log scale.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 11.0))
    fig.subplots_adjust(left=0.1, right=0.97, top=0.95, bottom=0.05, hspace=0.12)
    ax_q, ax_u, ax_gap, ax_v = fig.subplots(4, 1, sharex=True)
    colors = [f"C{i}" for i in range(len(rollout.joint_names))]
    rows = _every(len(rollout.t))
    t = rollout.t[rows]
    for j, (name, color) in enumerate(zip(rollout.joint_names, colors, strict=True)):
        ax_q.plot(t, rollout.q[rows, j], color=color, label=f"{name}")
        ax_q.plot(t, rollout.q_ref[rows, j], color=color, linestyle=":", linewidth=1.0)
        ax_u.plot(t, rollout.u[rows, j], color=color, linewidth=0.8, label=f"U {name}")
        ax_u.plot(t, rollout.u_nc[rows, j], color=color, linestyle="--", linewidth=1.2,
                  label=f"U_NC {name}")
        ax_u.plot(t, rollout.tau_ref[rows, j], color=color, linestyle=":", linewidth=1.5,
                  label=f"RNEA(ref) {name}")
        ax_gap.plot(t, rollout.u_nc[rows, j] - rollout.tau_ref[rows, j], color=color,
                    linewidth=0.8, label=name)
    ax_q.set_ylabel("joint angle [rad]")
    ax_q.legend(loc="upper right", fontsize="small", title="dotted: reference",
                title_fontsize="small")
    ax_u.set_ylabel("torque [N m]")
    ax_u.legend(loc="upper right", fontsize="x-small", ncol=3)
    ax_gap.set_ylabel("U_NC - RNEA(ref) [N m]")
    ax_gap.legend(loc="upper right", fontsize="x-small", ncol=2)
    lyapunov = rollout.lyapunov[rows]
    lyapunov = np.where(lyapunov > 0, lyapunov, np.nan)
    ax_v.semilogy(t, lyapunov, color="k", linewidth=0.8)
    ax_v.set_ylabel("Lyapunov V (eq. 9)")
    ax_v.set_xlabel("time [s]")
    for ax in (ax_q, ax_u, ax_gap, ax_v):
        ax.grid(True, alpha=0.3)
    status = "diverged: " + (rollout.stop_reason or "") if rollout.diverged else ""
    fig.suptitle(" ".join(part for part in (title, status) if part))
    return fig


def plot_comparison(rollouts: dict[str, Rollout], title: str = "") -> Figure:
    """Controllers overlaid: tracking-error norm (log), torque norm, and U_NC - RNEA(ref)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 8.0))
    fig.subplots_adjust(left=0.1, right=0.97, top=0.94, bottom=0.07, hspace=0.12)
    ax_e, ax_u, ax_gap = fig.subplots(3, 1, sharex=True)
    for name, rollout in rollouts.items():
        rows = _every(len(rollout.t))
        t = rollout.t[rows]
        error = np.linalg.norm(rollout.error[rows], axis=1)
        ax_e.semilogy(t, np.where(error > 0, error, np.nan), label=name, linewidth=1.0)
        ax_u.plot(t, np.linalg.norm(rollout.u[rows], axis=1), label=name, linewidth=0.8)
        gap = np.linalg.norm(rollout.u_nc[rows] - rollout.tau_ref[rows], axis=1)
        ax_gap.semilogy(t, np.where(gap > 0, gap, np.nan), label=name, linewidth=0.8)
    ax_e.set_ylabel("|q - q_ref| [rad]")
    ax_u.set_ylabel("|U| [N m]")
    ax_gap.set_ylabel("|feedforward - RNEA(ref)| [N m]")
    ax_gap.set_xlabel("time [s]")
    for ax in (ax_e, ax_u, ax_gap):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
    fig.suptitle(title)
    return fig


def plot_paper(rollouts: dict[str, Rollout]) -> Figure:
    """The three paper cases side by side, like the paper's Figs. 5-7.

    Top row: joint angles with the reference; bottom row: U (solid), U_NC (dashed) and
    RNEA along the reference (dotted).
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.0 * len(rollouts), 7.0))
    fig.subplots_adjust(left=0.07, right=0.98, top=0.94, bottom=0.08, hspace=0.1,
                        wspace=0.15)
    axes = fig.subplots(2, len(rollouts), sharex=True, squeeze=False)
    for column, (name, rollout) in enumerate(rollouts.items()):
        ax_q, ax_u = axes[0, column], axes[1, column]
        rows = _every(len(rollout.t))
        t = rollout.t[rows]
        for j, joint in enumerate(rollout.joint_names):
            color = f"C{j}"
            ax_q.plot(t, rollout.q[rows, j], color=color, label=joint)
            ax_q.plot(t, rollout.q_ref[rows, j], color=color, linestyle=":")
            ax_u.plot(t, rollout.u[rows, j], color=color, linewidth=0.6)
            ax_u.plot(t, rollout.u_nc[rows, j], color=color, linestyle="--")
            ax_u.plot(t, rollout.tau_ref[rows, j], color=color, linestyle=":")
        ax_q.set_title(name)
        ax_u.set_xlabel("time [s]")
        ax_u.set_ylim(np.percentile(rollout.u, 0.5) - 5, np.percentile(rollout.u, 99.5) + 5)
        for ax in (ax_q, ax_u):
            ax.grid(True, alpha=0.3)
    axes[0, 0].set_ylabel("joint angle [rad]")
    axes[1, 0].set_ylabel("torque [N m]: U, U_NC --, RNEA(ref) :")
    axes[0, 0].legend(loc="upper right", fontsize="small")
    return fig
