"""Before a run: can the actuators hold the target, and do the gains break stiction in time.

A target whose gravity torque G(q_ref) needs more than an actuator delivers cannot be
reached, whatever the controller: the arm sags away and the actuator saturates for the
rest of the run. The check compares G(q_ref) with :data:`HOLD_SHARE` of each effort
limit, the rest left for the feedback that keeps the arm there (and for the estimate's
error); :func:`holdable_start` finds a start near a pose that fails it. Where G comes
from is the gain design's business: identified model-free at the pose for ``auto``
(:func:`rnc.design.identification.identify_inertia`), from the model for the model-based
designs.

A joint whose Coulomb friction is more than the gains push with on the move's error,
until past the run's end (:func:`breakaway_times`), never moves: such a run is refused
(:func:`check_breakaway`), as a preset's friction taken as a share of a placeholder effort
limit does (finger_edu's 1000 N m under ``industrial``: 20 N m on a 6e-4 kg m^2 finger).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..exceptions import ConfigError, StictionError

#: Share of each effort limit the gravity torque at the target may take; the rest is
#: left for the feedback that holds the arm there and for the estimate's error.
HOLD_SHARE = 0.9
#: Halvings of the move when searching the furthest feasible target on the way.
SEARCH_STEPS = 12
#: Newton steps at most when searching a holdable start (two G readings each).
START_TRIES = 12
#: How far the searched joint is moved to read its gravity torque's slope [rad].
START_PROBE = 0.1
#: The largest move of the searched joint in one Newton step [rad].
START_STEP = 0.5

#: G(q) at a pose [N m].
GravityAt = Callable[[np.ndarray], np.ndarray]


class InfeasibleTargetError(ConfigError):
    """The actuators cannot hold the arm at the requested target against gravity."""


@dataclass(frozen=True)
class HoldCheck:
    """The gravity torque at a pose against the effort limits.

    Attributes:
        gravity: G(q) [N m].
        effort: effort limits [N m] (inf: none).
        share: :data:`HOLD_SHARE`.
    """

    gravity: np.ndarray
    effort: np.ndarray
    share: float = HOLD_SHARE

    @property
    def ratios(self) -> np.ndarray:
        """|G| / effort per joint (0 without a limit)."""
        finite = np.isfinite(self.effort) & (self.effort > 0)
        return np.where(finite, np.abs(self.gravity) / np.where(finite, self.effort, 1.0),
                        np.where(self.effort == 0, np.inf, 0.0))

    @property
    def fits(self) -> bool:
        """Every joint's |G| within ``share`` of its limit."""
        return bool(np.all(self.ratios <= self.share))

    @property
    def worst(self) -> int:
        """The joint closest to (or furthest past) its limit."""
        return int(np.argmax(self.ratios))


def furthest_feasible(q0: np.ndarray, q_ref: np.ndarray, gravity_at: GravityAt,
                      effort: np.ndarray, share: float = HOLD_SHARE,
                      steps: int = SEARCH_STEPS) -> float | None:
    """The largest share s of the move to a pose the bisection finds holdable.

    The pose is q0 + s (q_ref - q0) (:class:`HoldCheck`); None when q0 itself is not
    holdable. Bisection between the start (holdable) and the target (not): the pose it returns was
    checked, though a longer feasible one may lie beyond a second boundary.
    """
    if not HoldCheck(gravity_at(q0), effort, share).fits:
        return None
    low, high = 0.0, 1.0
    for _ in range(steps):
        middle = 0.5 * (low + high)
        if HoldCheck(gravity_at(q0 + middle * (q_ref - q0)), effort, share).fits:
            low = middle
        else:
            high = middle
    return low


def check_target(names: Sequence[str], q0: np.ndarray, q_ref: np.ndarray, effort: np.ndarray,
                 gravity_at: GravityAt, source: str, *, given: bool,
                 notice: Callable[[str], None] | None = None) -> np.ndarray:
    """The target to run to: ``q_ref`` if it is holdable, else refused or shortened.

    Args:
        names: the joints' names.
        q0: the start pose [rad].
        q_ref: the target [rad].
        effort: effort limits [N m] (inf: none).
        gravity_at: G(q) [N m], identified or from the model.
        source: where G comes from, for the messages.
        given: the user asked for ``q_ref``: an infeasible one is refused, naming a
            feasible target on the way. A default target is shortened to that one,
            said through ``notice``.
        notice: where a shortened default target is said (None: not said).

    Returns:
        The target, ``q_ref`` or the feasible one on the way to it.

    Raises:
        InfeasibleTargetError: ``given`` and infeasible, or not even q0 is holdable.
    """
    check = HoldCheck(gravity_at(q_ref), effort)
    if check.fits:
        return q_ref
    j = check.worst
    need = (f"holding q_ref against gravity needs {abs(check.gravity[j]):.3g} N m on "
            f"{names[j]} ({source}), more than {check.share:.0%} of its effort limit "
            f"{effort[j]:.3g} N m")
    share = furthest_feasible(q0, q_ref, gravity_at, effort)
    if share is None:
        start = HoldCheck(gravity_at(q0), effort)
        k = start.worst
        raise InfeasibleTargetError(
            f"{need}; even the start q0 needs {abs(start.gravity[k]):.3g} N m on {names[k]} "
            f"of its {effort[k]:.3g} N m: choose a pose the actuators can hold (--q0, --qref)")
    target = q0 + share * (q_ref - q0)
    text = ",".join(f"{x:.6g}" for x in target)
    if given:
        raise InfeasibleTargetError(
            f"{need}; a feasible target on the way there ({share:.0%} of the move): "
            f"--qref={text}")
    if notice is not None:
        notice(f"rnc: the default target is shortened to {share:.0%} of its move: {need}; "
               f"running to --qref={text}")
    return target


def holdable_start(q0: np.ndarray, gravity_at: GravityAt, effort: np.ndarray,
                   low: np.ndarray, high: np.ndarray, share: float = HOLD_SHARE,
                   tries: int = START_TRIES) -> np.ndarray | None:
    """A start the actuators can hold, found from q0 by moving the worst joint; None if not.

    Each try moves the joint whose |G| takes the largest share of its limit by one secant
    (Newton) step on its own gravity torque: the slope from G at the pose and at the
    joint moved by :data:`START_PROBE`, and the step that brings its torque to half of
    ``share`` of its limit, at most :data:`START_STEP` and inside [low, high]. Balanced
    poses (a hanging arm, an upright torso) are where G is small, on either side of the
    joint: following the sag (the acceleration at rest) finds the hanging arm, but tips a
    torso over. Model-free with an identified ``gravity_at``; it reads G at up to
    2 ``tries`` poses.

    Args:
        q0: the pose to start the search from [rad].
        gravity_at: G(q) [N m], identified or from the model.
        effort: effort limits [N m] (inf: none).
        low: the lowest pose the search may reach [rad].
        high: the highest [rad].
        share: the share of each limit G may take (:class:`HoldCheck`).
        tries: Newton steps at most.

    Returns:
        q0 if it is holdable, a holdable pose near it, or None if the search found none.
    """
    pose = np.array(q0, dtype=float)
    for attempt in range(tries + 1):
        gravity = gravity_at(pose)
        check = HoldCheck(gravity, effort, share)
        if check.fits:
            return pose
        if attempt == tries:
            break
        j = check.worst
        probe = pose.copy()
        probe[j] += START_PROBE if pose[j] + START_PROBE <= high[j] else -START_PROBE
        slope = (gravity_at(probe)[j] - gravity[j]) / (probe[j] - pose[j])
        aim = np.sign(gravity[j]) * 0.5 * share * effort[j]
        if not np.isfinite(slope) or slope == 0.0:
            return None
        step = float(np.clip((aim - gravity[j]) / slope, -START_STEP, START_STEP))
        moved = float(np.clip(pose[j] + step, low[j], high[j]))
        if moved == pose[j]:
            return None  # at its range's end: this joint cannot take the load off
        pose[j] = moved
    return None


def breakaway_times(kp: np.ndarray, ki: np.ndarray, move: np.ndarray,
                    coulomb: np.ndarray) -> np.ndarray:
    """When each joint's stiction gives, stuck at the start while the others move [s].

    While a joint sticks its error stays the move's, and the law pushes on it as the PID
    its parameters are (:func:`rnc.control.pid.pid_gains`): Kp_jj |e| at once, then
    Ki_jj |e| more each second, once the other joints have reached their targets (the
    gains' off-diagonal terms then push no more; while the others still err, they may
    push with or against it). The joint breaks away once that reaches its Coulomb
    friction: (F_c - Kp_jj |e|) / (Ki_jj |e|); 0 where it is reached at once or the joint
    has nothing to move, inf where it never is.

    Args:
        kp: the proportional gain, d x d [N m/rad].
        ki: the integral gain, d x d [N m/(rad s)].
        move: q_ref - q0 [rad].
        coulomb: F_c per joint [N m].
    """
    error = np.abs(np.asarray(move, dtype=float))
    short = np.maximum(np.asarray(coulomb, dtype=float) - np.diag(kp) * error, 0.0)
    pushed = np.diag(ki) * error
    stuck = (short > 0.0) & (error > 0.0)
    with np.errstate(divide="ignore"):
        return np.where(stuck, short / np.where(stuck, pushed, 1.0), 0.0)


def check_breakaway(names: Sequence[str], times: np.ndarray, coulomb: np.ndarray,
                    duration: float, share: float | None = None,
                    effort: np.ndarray | None = None,
                    notice: Callable[[str], None] | None = None) -> None:
    """Refuse a run in which a joint's stiction outlasts it (:func:`breakaway_times`).

    Args:
        names: the joints' names.
        times: when each joint breaks away [s].
        coulomb: F_c per joint [N m].
        duration: t_f [s].
        share: F_c as a share of the effort limits (a preset's), for the message.
        effort: the effort limits [N m], with ``share``.
        notice: where to say it instead of refusing (a duration the user chose: a short
            run is theirs to watch); None: refuse.

    Raises:
        StictionError: no ``notice``; naming the joint, its friction, when it would
            break away and the run's duration.
    """
    j = int(np.argmax(times))
    if not times[j] > duration:
        return
    origin = ("" if share is None or effort is None
              else f", {share:.0%} of its effort limit {effort[j]:.3g} N m")
    text = (f"{names[j]} would stick for the whole run: the gains push on its error with "
            f"less than its Coulomb friction ({coulomb[j]:.3g} N m{origin}) until "
            f"{times[j]:.3g} s, and the run ends at {duration:.3g} s")
    if notice is not None:
        notice(f"rnc: {text}")
        return
    raise StictionError(
        f"{text}; give the drive's own friction (--friction VISCOUS,COULOMB; a preset's "
        "share of a placeholder limit is no drive's) or a longer --duration")
