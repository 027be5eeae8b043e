"""Model-free inertia estimate: torque pulses on the plant, measured accelerations."""

from __future__ import annotations

from collections.abc import Callable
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
        gravity: the torque that holds the arm at the pose, G(q): first -M a_0 from the
            accelerations a_0 measured at rest with no torque, then the torque found to
            hold it (:func:`holding_torque`) [N m].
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
    hold_window: int = 32,
    hold_tries: int = 20,
    hold_tolerance: float = 1e-3,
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
    cannot make the estimate indefinite. G = -M a_0 is then only as good as M: where
    friction holds some joints while others slide, the columns read the constrained arm
    and M may be several times off (UR5's wrist_1 30x under ``industrial``), and G with it
    (20 N m of wrist_1's 28 N m limit). So -M a_0 is only the first guess of G, which
    :func:`holding_torque` refines by holding the arm: G is the torque under which it stays
    still, whatever M's error. Uses only ``plant.step`` and ``plant.measure``: no model.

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
        hold_window: periods each trial torque of :func:`holding_torque` is held.
        hold_tries: Newton steps of :func:`holding_torque` at most (0: G = -M a_0).
        hold_tolerance: :func:`holding_torque` stops once its next correction of G is
            below this share of each joint's effort limit (of ``min_pulse`` where the
            limit is missing).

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
    guess = np.where(held, 0.0, -inertia @ at_rest)
    drives = plant.effort_limit  # what they deliver (inf: no limit), not the file's 0
    scale = np.where(np.isfinite(drives), drives, min_pulse)
    gravity = holding_torque(probe, inertia, guess, drives, resolution, hold_window,
                             hold_tries, hold_tolerance * scale)
    return InertiaEstimate(inertia, inverse, pulses, probe.steps, probe.drift, gravity)


def holding_torque(probe: _Probe, inertia: np.ndarray, guess: np.ndarray,
                   limits: np.ndarray, resolution: np.ndarray, size: int, tries: int,
                   tolerance: np.ndarray) -> np.ndarray:
    """The torque that holds the arm still at the pose: G(q), model-free, from ``guess``.

    Newton on the acceleration measured late in a window of ``size`` periods from rest
    under a constant torque (:meth:`_Probe.acceleration`; the drives' delay and lag are
    over by then): tau <- tau - s B a, with B the estimated M at first, s halved
    (backtracking) until |a| falls, and B updated after each step with the response
    measured (Broyden's secant update), so that a wrong M only slows the first steps.
    Where those stall, secant sweeps joint by joint. They stop where the arm stays still
    (or within the stiction band where friction holds a joint: an error below its
    Coulomb friction), where |a| is within what the encoders resolve, or where the next
    correction of G is within ``tolerance``. A joint its effort limit cannot hold (the
    drive saturates, and the joint still sags there) is given the Newton step beyond the
    limit from the best torque tried, at least the limit: G past the limit, as the
    feasibility check needs.

    Args:
        probe: the windows on the plant.
        inertia: the estimated M [kg m^2].
        guess: the first torque tried, -M a_0 [N m].
        limits: effort limits [N m] (inf: none).
        resolution: the encoders' resolution per joint [rad or m] (0: exact).
        size: periods each trial torque is held.
        tries: Newton steps at most.
        tolerance: the correction of G small enough to stop at, per joint [N m].
    """
    if tries < 1:
        return guess
    cap = np.where(np.isfinite(limits), limits, np.inf)
    torque = np.clip(guess, -cap, cap)
    acceleration, spread = probe.acceleration(torque, size)
    # Below this each joint's late motion is within a count or two of the encoders, or
    # within twice the standard error of the repeats' mean (noise): what the
    # measurement resolves, so that noise does not keep the steps going.
    floor = np.maximum(2.0 * resolution / (probe.late_span(size) * probe.plant.config.dt) ** 2,
                       2.0 * spread)

    def settled(torque_step: np.ndarray) -> np.ndarray:
        return (np.abs(acceleration) <= floor) | (np.abs(torque_step) <= tolerance)

    jacobian = np.array(inertia, dtype=float)  # d torque / d acceleration, Broyden-updated
    for _ in range(tries):
        step, cost = -jacobian @ acceleration, np.linalg.norm(acceleration)
        if np.all(settled(step)):
            break
        for _ in range(_HALVINGS):
            trial = np.clip(torque + step, -cap, cap)
            moved = probe.acceleration(trial, size)[0]
            if np.linalg.norm(moved) < cost:
                break
            step *= 0.5
        else:
            break  # no step along -B a makes the arm move less: the sweeps go on
        # Broyden's update along the step taken: where M is off (friction, a pose far
        # from the linear one) the next steps learn the arm's response as measured.
        change, pushed = moved - acceleration, trial - torque
        jacobian += np.outer(pushed - jacobian @ change, change) / (change @ change)
        torque, acceleration = trial, moved
    # Where the Newton steps stalled (friction holding some joints while others slide
    # makes the arm's response piecewise), joint by joint: a secant on each joint's own
    # acceleration (Gauss-Seidel, which converges on the positive definite M^-1).
    for _ in range(_SWEEPS):
        todo = np.flatnonzero(~settled(-np.diag(jacobian) * acceleration))
        if not len(todo):
            break
        for j in todo:
            torque, acceleration = _secant(probe, int(j), torque, acceleration, jacobian[j, j],
                                           cap[j], floor[j], size)
    # A drive at its limit whose joint still sags cannot hold it: |G| is past the limit,
    # as far as the last Newton step says (at least the limit). Elsewhere, the best torque
    # measured, not an extrapolation through B.
    beyond = torque - jacobian @ acceleration
    sagging = (np.abs(torque) >= cap) & (np.abs(acceleration) > floor) & (
        acceleration * torque < 0.0)  # only where the cap is finite: |torque| reached it
    reach = np.where(beyond * torque > 0.0, np.abs(beyond), 0.0)
    past = np.sign(torque) * np.maximum(reach, np.where(sagging, cap, 0.0))
    return np.where(sagging, past, torque)


def _secant(probe: _Probe, j: int, torque: np.ndarray, acceleration: np.ndarray,
            slope: float, cap: float, floor: float, size: int
            ) -> tuple[np.ndarray, np.ndarray]:
    """Joint j's torque moved to stop its own acceleration: the best (torque, a) measured.

    The first step divides by ``slope`` (B's diagonal), the next by the measured one.
    """
    before, reading = torque[j], acceleration[j]
    target = float(np.clip(before - slope * reading, -cap, cap))
    for _ in range(_SECANT_STEPS):
        trial = torque.copy()
        trial[j] = target
        moved = probe.acceleration(trial, size)[0]
        if abs(moved[j]) < abs(acceleration[j]):
            torque, acceleration = trial, moved
        if abs(moved[j]) <= floor or moved[j] == reading or target == before:
            break
        before, reading, target = target, moved[j], float(np.clip(
            target - moved[j] * (target - before) / (moved[j] - reading), -cap, cap))
    return torque, acceleration


#: Halvings of a Newton step of :func:`holding_torque` before it gives up.
_HALVINGS = 8
#: Joint-by-joint sweeps of :func:`holding_torque` after the Newton steps, at most.
_SWEEPS = 4
#: Secant steps per joint and sweep, at most.
_SECANT_STEPS = 4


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
        moves = np.mean(self._repeated(lambda: [self._window(joint, level * profile)
                                                for level in (0.0, pulse, 2.0 * pulse)]),
                        axis=0)
        rest = moves[0] / (dt * dt * size * (size + 1) / 2)
        second = moves[2][joint] - moves[0][joint]
        share = (moves[1][joint] - moves[0][joint]) / second if second > 0 else 0.0
        return (moves[2] - moves[1]) / (pulse * weight), rest, float(share)

    @staticmethod
    def late_span(size: int) -> int:
        """Periods between the three readings of :meth:`acceleration`."""
        return (size - size // 4) // 2

    def acceleration(self, torque: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
        """From rest at the pose, ``torque`` held: the acceleration late in the window.

        The second difference of the positions read at periods W/4, W/4 + h and
        W/4 + 2 h (h = :meth:`late_span`), so that the drives' delay and lag of a few
        periods, over by W/4, do not enter it; averaged over the repeats, with the
        standard error of that mean (0 for one repeat).
        """
        span = self.late_span(size)
        marks = [size // 4 + i * span for i in range(3)]
        held = np.broadcast_to(torque, (marks[-1], len(torque)))
        positions = self._repeated(lambda: self._positions(held, marks))
        each = (positions[:, 2] - 2.0 * positions[:, 1] + positions[:, 0]) / (
            span * self.plant.config.dt) ** 2
        spread = (each.std(axis=0, ddof=1) / np.sqrt(len(each)) if len(each) > 1
                  else np.zeros(each.shape[1]))
        return each.mean(axis=0), spread

    def _window(self, joint: int, torques: np.ndarray) -> np.ndarray:
        """From the pose at rest, the positions read after ``torques`` on ``joint`` [rad]."""
        applied = np.zeros((len(torques), self.plant.model.nv))
        applied[:, joint] = torques
        before, after = self._positions(applied, [0, len(torques)])
        return after - before

    def _repeated(self, read: Callable[[], Any]) -> np.ndarray:
        """``read()`` once per repeat, stacked; two that read the same positions end them.

        The same positions twice: nothing random in the arm or its sensors (a noiseless
        simulation), and more repeats would read them again.
        """
        readings = []
        for _ in range(self.repeats):
            readings.append(read())
            if len(readings) == 2 and np.array_equal(readings[0], readings[1]):
                del readings[1]
                break
        return np.array(readings)

    def _positions(self, torques: np.ndarray, marks: list[int]) -> np.ndarray:
        """From the pose at rest, ``torques[k]`` in period k: positions after each mark.

        ``marks``: periods, increasing (0: at rest); the rows of ``torques`` up to the
        last are applied. Returns (len(marks), d) [rad or m].
        """
        plant = self.plant
        plant.reset_state(*self.start)
        read = np.zeros((len(marks), plant.model.nv))
        done = 0
        for i, mark in enumerate(marks):
            for torque in torques[done:mark]:
                plant.step(torque)
            done = mark
            read[i] = plant.measure()[0]
        self.steps += done
        self.drift = max(self.drift, float(np.abs(plant.q - self.start[0]).max()))
        return read


#: The identification shows a progress bar once it has taken this long [s].
PROGRESS_DELAY = 1.0


def _progress_bar(total: int, progress: bool) -> Any:
    """A bar over the repeats on standard error, shown after :data:`PROGRESS_DELAY`."""
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc="identifying inertia", unit="joint", leave=False,
                delay=PROGRESS_DELAY, mininterval=0.5)
