"""Model-free inertia estimate: torque pulses on the plant, measured accelerations."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import ConfigError
from ..sim.plant import Plant


@dataclass(frozen=True)
class InertiaEstimate:
    """A joint-space inertia estimate and how it was obtained.

    Attributes:
        inertia: estimated M (symmetric) [kg m^2].
        inverse: estimated M^-1, as measured.
        pulses: torque pulse per joint [N m].
        steps: control periods the identification took.
        drift: largest joint motion during the identification [rad].
        gravity: the torque that holds the arm at the pose, G(q) = -M a_0 from the
            accelerations a_0 measured at rest with no torque [N m].
        source: ``"identified"`` (model-free) or ``"model"`` (Pinocchio's mass matrix).
    """

    inertia: np.ndarray
    inverse: np.ndarray
    pulses: np.ndarray
    steps: int
    drift: float
    gravity: np.ndarray
    source: str = "identified"


def identify_inertia(
    plant: Plant,
    pulse_fraction: float = 0.05,
    min_pulse: float = 0.1,
    repeats: int = 16,
    floor: float = 1e-3,
    progress: bool = False,
    window: int = 16,
    max_window: int = 512,
    counts: float = 50.0,
    max_move: float = 0.02,
) -> InertiaEstimate:
    """Estimate M at the plant's current pose from measured positions alone.

    From rest at the pose, three windows of W periods each: no torque, a pulse tau_j e_j
    held for W / 2 periods then none, and the same with 2 tau_j. Semi-implicit Euler
    gives q_W - q_0 = dt^2 sum_k (W - k) a_k from rest, so the pulse's column of M^-1 is
    the difference of the two pulses' displacements over dt^2 sum_k (W - k) (tau_2k -
    tau_1k): gravity, Coriolis and the slow sag cancel in each pulse's window against the
    same window at rest, and a Coulomb friction that the joint slides against in both
    pulses cancels between them. The windows read the sensors' positions, so that
    encoders and noise are in the estimate as on a robot; each joint's W doubles (up to
    ``max_window``) until its own displacement is ``counts`` encoder steps (quantised
    sensors), its pulse shrinks while the larger pulse would move it more than
    ``max_move`` (a light joint behind a large effort limit: the estimate is a
    linearisation at the pose), and a delay or a torque lag of a few periods shifts the
    pulse by a fraction of W; a joint that reads a non-positive column, does not move at
    the longest window, or moves under the first pulse less than :data:`_SLIDING_SHARE`
    of its move under the second (stiction above the pulse, or friction read as inertia)
    has its pulse raised fourfold, up to half its effort limit, its window back to the
    first, and is never shrunk back to the pulse stiction held; one still held at that
    pulse gets no gravity (stiction holds it). A light joint behind a large limit whose
    first pulse both reads friction and carries it too far keeps that reading: neither a
    smaller nor a larger pulse reads it better. Each repeat starts again from the pose at
    rest (in simulation, :meth:`Plant.reset_state`; on a robot, after bringing it back),
    and repeats average out the noise (two repeats that read the same positions, as in a
    noiseless simulation, end them). The window at rest measures a_0 = -M^-1 G(q): the
    gravity estimate (zero where stiction holds the arm). The measured M^-1 is
    symmetrised and its eigenvalues floored at ``floor`` times the largest, so that noise
    cannot make the estimate indefinite. Uses only ``plant.step`` and ``plant.measure``:
    no model.

    Args:
        plant: the arm, at the pose of interest and at rest.
        pulse_fraction: the first pulse as a fraction of each joint's effort limit.
        min_pulse: smallest pulse [N m], used where the limit is missing or small.
        repeats: how many pulse sequences per joint are averaged (noise).
        floor: smallest eigenvalue of the estimated M^-1, relative to its largest.
        progress: show a progress bar (one step per joint) on standard error when the
            identification takes more than a second.
        window: the first window W [periods].
        max_window: the longest window [periods].
        counts: the displacement a window aims at, in encoder steps.
        max_move: the largest displacement the larger pulse may cause [rad or m], at
            least twice ``counts`` encoder steps.

    Returns:
        The estimate; the plant has moved on by ``steps`` periods.
    """
    if repeats < 1:
        raise ConfigError(f"repeats must be >= 1, got {repeats}")
    d, dt = plant.model.nv, plant.config.dt
    limits = plant.robot.effort_limits
    pulses = np.maximum(np.where(np.isfinite(limits), pulse_fraction * limits, 0.0), min_pulse)
    # The larger pulse (twice this) stays within the effort limit.
    strongest = np.maximum(np.where(np.isfinite(limits), 0.5 * limits, 64.0 * pulses), pulses)
    resolution = plant.world.sensors.resolutions[0]
    start = (plant.q.copy(), plant.v.copy())
    inverse = np.zeros((d, d))
    probe = _Probe(plant, start, repeats)
    bar = _progress_bar(d, progress)
    try:
        at_rest, held = np.zeros(d), np.zeros(d, dtype=bool)
        for j in range(d):
            # With exact sensors, still a displacement that friction cannot hide in.
            aim = max(counts * resolution[j], _MIN_MOVE_SHARE * max_move)
            column, rest, pulses[j], held[j] = _search(
                probe, j, pulses[j], strongest[j], window, max_window, aim,
                max(max_move, 2.0 * aim), dt)
            inverse[:, j] = column
            at_rest += rest / d
            if bar is not None:
                bar.update()
    finally:
        if bar is not None:
            bar.close()
    values, vectors = np.linalg.eigh(0.5 * (inverse + inverse.T))
    values = np.maximum(values, floor * values.max())
    inverse = (vectors * values) @ vectors.T
    inertia = (vectors / values) @ vectors.T
    inertia = 0.5 * (inertia + inertia.T)
    # A joint friction holds at the strongest pulse has no column to read: its drive
    # need not hold it against gravity either (stiction does).
    gravity = np.where(held, 0.0, -inertia @ at_rest)
    return InertiaEstimate(inertia, inverse, pulses, probe.steps, probe.drift, gravity)


def _search(probe: _Probe, j: int, pulse: float, strongest: float, size: int,
            max_window: int, aim: float, largest: float, dt: float
            ) -> tuple[np.ndarray, np.ndarray, float, bool]:
    """Joint j's column of M^-1, the rest window's acceleration, its pulse, and if held.

    Held: friction still held the joint at the strongest pulse.

    The window doubles until the joint moves ``aim``; the pulse shrinks while the larger
    one would move it more than ``largest``, and grows where friction held it.
    """
    stuck = 0.0  # the largest pulse found not to move the joint (stiction)
    initial = size  # the window a grown pulse starts again from
    for _ in range(_MAX_TRIES):
        column, rest, share = probe.column(j, pulse, size)
        moved = abs(column[j]) * pulse * dt * dt * size * size / 8
        # A joint that did not slide in both pulses reads a column of any sign (M^-1's
        # own diagonal is positive), or none at the longest window, or a first pulse that
        # moved it less than the linear half of the second's move (it slid part of the
        # window, or not at all, and the column reads friction): friction held it.
        partial = column[j] > 0.0 and moved >= aim and share < _SLIDING_SHARE
        held = column[j] <= 0.0 or (moved < aim and size >= max_window) or partial
        if partial and 2.0 * moved > largest:
            # A light joint behind a large limit: a smaller pulse would read more of the
            # friction, a larger one carry the joint further. This reading is the best.
            break
        if 2.0 * moved > largest and pulse > 2.0 * stuck:
            # Too far (linear in the pulse once it slides): aim at half the largest move,
            # staying above the pulse stiction held.
            pulse = max(pulse * 0.25 * largest / moved, 2.0 * stuck)
        elif held and pulse < strongest:
            # Coulomb friction above the pulse: both pulses must slide for it to cancel,
            # so the pulse grows, and the window starts again from the first (the long
            # one that looked for a move stiction withheld would carry it too far).
            stuck, pulse, size = pulse, min(4.0 * pulse, strongest), initial
        elif moved < aim and size < max_window:
            size *= 2
        else:
            break
    return column, rest, pulse, bool(held and pulse >= strongest)


#: Windows tried per joint at most (doublings of W, shrinkings and growths of the pulse).
_MAX_TRIES = 12
#: The smallest displacement a window aims at, as a share of ``max_move``.
_MIN_MOVE_SHARE = 1e-3
#: The least share of the second pulse's move the first must make, both from the window
#: at rest: 1/2 for a linear response; (p - F) / (2 p - F) for a joint sliding from rest
#: against a Coulomb friction F, so this share wants the pulse p >= 3 F, above the 2 F
#: that keeps the joint sliding after the pulse ends.
_SLIDING_SHARE = 0.4


class _Probe:
    """The pulse windows of :func:`identify_inertia`, averaged over the repeats."""

    def __init__(self, plant: Plant, start: tuple[np.ndarray, np.ndarray],
                 repeats: int) -> None:
        self.plant, self.start, self.repeats = plant, start, repeats
        self.steps, self.drift = 0, 0.0

    def column(self, joint: int, pulse: float, size: int
               ) -> tuple[np.ndarray, np.ndarray, float]:
        """Column ``joint`` of M^-1, the acceleration at rest, and the first pulse's share.

        The share: the first pulse's move of the joint over the second's, both from the
        window at rest (1/2 where the response is linear in the pulse).
        """
        dt = self.plant.config.dt
        profile = np.zeros(size)
        profile[: max(1, size // 2)] = 1.0
        weight = dt * dt * float(np.sum((size - np.arange(size)) * profile))
        readings = []
        for _ in range(self.repeats):
            readings.append([self._window(joint, level * profile)
                             for level in (0.0, pulse, 2.0 * pulse)])
            if len(readings) == 2 and np.array_equal(readings[0], readings[1]):
                # Nothing random in the arm or its sensors (a noiseless simulation):
                # more repeats would read the same positions again.
                del readings[1]
                break
        moves = np.mean(readings, axis=0)
        rest = moves[0] / (dt * dt * size * (size + 1) / 2)
        second = moves[2][joint] - moves[0][joint]
        share = (moves[1][joint] - moves[0][joint]) / second if second > 0 else 0.0
        return (moves[2] - moves[1]) / (pulse * weight), rest, float(share)

    def _window(self, joint: int, torques: np.ndarray) -> np.ndarray:
        """From the pose at rest, the positions read after ``torques`` on ``joint`` [rad]."""
        plant = self.plant
        plant.reset_state(*self.start)
        before = plant.measure()[0].copy()
        tau = np.zeros(plant.model.nv)
        for torque in torques:
            tau[joint] = torque
            plant.step(tau)
        self.steps += len(torques)
        self.drift = max(self.drift, float(np.abs(plant.q - self.start[0]).max()))
        return plant.measure()[0] - before


#: The identification shows a progress bar once it has taken this long [s].
PROGRESS_DELAY = 1.0


def _progress_bar(total: int, progress: bool) -> Any:
    """A bar over the repeats on standard error, shown after :data:`PROGRESS_DELAY`."""
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc="identifying inertia", unit="joint", leave=False,
                delay=PROGRESS_DELAY, mininterval=0.5)
