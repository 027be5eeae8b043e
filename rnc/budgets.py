"""Every size that scales memory or time, checked against a stated budget before any work.

Each budget is a named constant whose docstring gives its number and why; each check
raises a :class:`~rnc.exceptions.ConfigError` (or the right :class:`~rnc.exceptions.RncError`)
that names the budget, the value and a value that fits, before anything is allocated.
They are called where the values enter: :class:`~rnc.control.neural.NeuralConfig`,
:class:`~rnc.studies.runs.RunSpec` and :func:`~rnc.studies.runs.prepare`,
:class:`~rnc.studies.sweep.SweepSpec`, the stability study, the benchmarks, the gate, the
run-file reader and the replays; so the Python API is held to them as the command is.

Long work is estimated from a cost per step measured on this project's 2-core machine
(``python scripts/step_cost.py``): an estimate over :data:`NOTICE_SECONDS` is printed
before the work starts, and one over :data:`MAX_WALL_TIME` is refused unless the caller
lifts the ceiling (``--yes``; ``max_wall_time=math.inf`` from Python).

This module imports numpy and the standard library only: the controller's configuration
(numpy only, for a robot's computer) uses it.
"""

from __future__ import annotations

import math
import os
import sys
import zipfile
import zlib
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import ConfigError, RunFileError

# --------------------------------------------------------------------------------------
# The law and the arm.

#: Most hidden neurons m of the neural law: 1024. Each arm holds W1 (2d x m), W2 (m x d),
#: their rates and the law's temporaries, about 18 d m floats at the peak (measured with
#: tracemalloc on Panda at m = 1024: 1.0 MB an arm, 0.27 GB for a batch of 256); a step
#: costs about 0.03 d m us more (scripts/step_cost.py; the controller's step at m = 1024
#: on 7 joints took 0.19 ms). The paper uses 1 and the designs 1 or 8.
MAX_HIDDEN = 1024
#: Most actuated joints of an arm: 64 (:attr:`rnc.urdf.gate.UrdfLimits.max_dof`).
#: Pinocchio's data needs about 64 nv^3 bytes and the law's Gram matrix is d x d; the
#: largest arm of the catalog has 7.
MAX_JOINTS = 64

# --------------------------------------------------------------------------------------
# Runs: steps, log, wall time.

#: Most control steps of one run (duration / dt): 1e10, 4 days of the single-arm loop
#: at its measured 35 us a step; it also keeps every step count exact in a float (< 2^53).
MAX_STEPS = 10**10
#: Most periods the gain design steps its linearised loop through (the move and 2 s
#: after it, :func:`rnc.studies.runs.prepare`): 1e7, about 2 min at the 12 us a period
#: measured (``prepare`` of table1 and UR5 at dt = 1e-5 s: 3.4-3.6 s for 2.8e5 periods).
MAX_DESIGN_STEPS = 10**7
#: The largest log a run may allocate [bytes]: 2e9 (``SimulationConfig.max_log_bytes``);
#: 10 min of a 7-joint arm at 1 kHz, every step logged, takes about 0.5 GB.
MAX_LOG_BYTES = 2e9
#: Floats per logged step and arm of a loop's log (:class:`rnc.sim.log.Log`): its
#: (steps, joints) arrays and (steps,) series; per step of its block of :data:`LOG_BLOCK`
#: steps; per step of the metrics' last-second ring. A test keeps them equal to the log's.
LOG_ARRAYS, LOG_SERIES = 15, 2
BLOCK_ARRAYS, BLOCK_SERIES = 13, 3
RING_ARRAYS, RING_SERIES = 3, 1
#: (block steps, joints) temporaries the online metrics hold at once while they take a
#: block (running sums, masks, the chatter's differences): 24, measured with tracemalloc
#: at about 19 on table1 (tests/test_budgets.py keeps the batch estimate above it).
METRICS_TEMPORARIES = 24
#: Steps a log writes at full rate before it flushes them (model torques, metrics).
LOG_BLOCK = 256
#: The most memory one batch of arms may take [bytes]: 2e9, the log's. Per arm it holds
#: blocks of torque and sensor noise (1024 periods x 3 d), the law's arrays (about 18 d m
#: floats), its state, and its log's block (256 steps) and last-second ring:
#: :func:`batch_bytes` counts them, about 0.9 MB an arm of 7 joints at 1 kHz (2200 arms).
MAX_BATCH_BYTES = MAX_LOG_BYTES

#: An estimate above this is printed before the work starts [s]: 60.
NOTICE_SECONDS = 60.0
#: An estimate above this is refused unless the caller lifts it (``--yes``) [s]: 3600,
#: an hour; a run the user did not expect to take that long is more likely a typo in
#: ``--duration`` or ``--dt`` than a wish.
MAX_WALL_TIME = 3600.0

#: The single-arm closed loop's cost per step [s]: STEP_BASE + STEP_PER_JOINT d +
#: STEP_PER_WEIGHT d m, the compiled kernel, every step logged. Measured by
#: ``scripts/step_cost.py`` on this project's 2-core machine, quiet: 34-41 us on table1,
#: UR5 and Panda at the designs' m (two runs; Panda once 62 us), 55 / 71 / 127 us at
#: m = 512.
STEP_BASE, STEP_PER_JOINT, STEP_PER_WEIGHT = 33e-6, 0.4e-6, 0.03e-6
#: The batched engine's cost per arm-step [s]: BATCH_PER_JOINT d + STEP_PER_WEIGHT d m +
#: BATCH_OVERHEAD / sqrt(N) for N arms (the same script, one thread: 20-22 us at N = 1,
#: 2.2-4.7 us at 16, 1.2-3.1 us at 256 on the three arms; within 2x above them).
BATCH_PER_JOINT, BATCH_OVERHEAD = 0.3e-6, 20e-6
#: The same loops with the numpy kernel take this many times longer (README, Performance:
#: 62-78 us against 34-39 us a step).
NUMPY_FACTOR = 2.0
#: Each physics sub-step beyond the first adds the plant's step [s] (README, Performance:
#: 6.7-6.9 us on table1).
SUBSTEP_SECONDS = 7e-6

# --------------------------------------------------------------------------------------
# Studies.

#: Most runs of one sweep: 1e6 (the plan is held in memory: 180 B a run measured, and
#: each run's row of runs.csv and summary).
MAX_RUNS = 1_000_000
#: Most runs (seeds x points) of one stability map: 100 000. Each run's law is built
#: before the first run (1.7 kB each measured on table1 and Panda, about 1500 a second),
#: and its batch member and row after; the default map has 243.
MAX_MAP_RUNS = 100_000
#: Most runs of one robustness card (entries x (nominal + evaluations x axes) x seeds):
#: 100 000, as a map's; every run's record (about 1 kB) is kept in the card. The default
#: card on one arm plans about 1100.
MAX_CARD_RUNS = 100_000
#: Most states of the extended sampled loop a map predicts with
#: (:mod:`rnc.design.extended_loop`): 200. Its eigenvalues cost n^3 per visited pose and
#: per sample of the nominal run, a few hundred per point (n = 11 d, 2 d more for a
#: velocity estimate, d per period of actuation delay, 3 d per period of sensor delay):
#: 0.04 s a matrix at n = 200 on one core of this machine, 0.27 s at 400 (measured). 200
#: is table1 with a 50-period delay, a 7-joint arm with a 15-period one.
MAX_LOOP_STATES = 200
#: Most timed repeats of ``rnc bench``: 1000 (the default is 5; more than a few dozen
#: add nothing to a minimum and a median).
MAX_REPEATS = 1000
#: Wall time of one repeat of ``rnc bench`` on one arm [s]: 4 (in-process, on this
#: project's 2-core machine shared with other work: 2.1-5.5 s a repeat on table1,
#: 5.7-10.5 s on Panda, plus 3-5 s once per arm).
BENCH_REPEAT_SECONDS = 4.0
#: Local worker processes per core: 2. The studies are CPU-bound (two workers on two
#: cores ran a sweep 1.34x faster, README), and each worker imports Pinocchio, numba and
#: rnc: 12 workers took 3.7 GB, about 0.3 GB each.
WORKERS_PER_CORE = 2

#: The longest wait for a Dask scheduler to answer [s]: 3600, the longest work accepted
#: without ``--yes``; distributed retries a refused connection until its timeout, so a
#: timeout without bound waits for ever.
MAX_SCHEDULER_TIMEOUT = MAX_WALL_TIME

# --------------------------------------------------------------------------------------
# Files.

#: Deepest nesting of a URDF's elements, a TOML file's arrays and tables, or a JSON
#: file's arrays and objects: 100. A URDF needs 5, the files rnc writes 4; the parsers
#: and serialisers of the standard library recurse once per level and stop at Python's
#: recursion limit (1000) with a RecursionError.
MAX_NESTING = 100
#: The most bytes a run file's arrays may hold, each and together (from their headers,
#: before inflating): :data:`MAX_LOG_BYTES`, since a run file rnc writes holds its log.
MAX_RUN_FILE_BYTES = MAX_LOG_BYTES
#: The most bytes of mesh files one replay page may embed, each file once at each scale
#: it is drawn at however many visuals name it (the page holds one copy): 100 MB, the
#: gate's cap on one mesh (``UrdfLimits.max_mesh_bytes``); the catalog's arms need at
#: most 21 MB (z1). A page costs about 20x its meshes in memory while it is built.
MAX_PAGE_MESH_BYTES = 100_000_000
#: The largest trajectory file read (``--trajectory FILE.csv``) [bytes]: 50 MB, about
#: 500 000 rows of a 7-joint arm written with 12 digits (8 min at 1 kHz).
MAX_TRAJECTORY_BYTES = 50_000_000
#: Most rows (waypoints) of a trajectory: 500 000. The reference keeps the positions and
#: their estimated velocities and accelerations, 3 x 8 d bytes a row (84 MB for 7 joints),
#: and the file is parsed row by row (about 1 s per 100 000 rows).
MAX_TRAJECTORY_ROWS = 500_000


# --------------------------------------------------------------------------------------
# Checks.


def check_hidden(hidden: Any, name: str = "hidden") -> int:
    """``hidden`` as an int if it is a whole number from 1 to :data:`MAX_HIDDEN`.

    Raises:
        ConfigError: naming the value, the budget and a value that fits.
    """
    whole = isinstance(hidden, (int, np.integer)) or (
        isinstance(hidden, (float, np.floating)) and math.isfinite(hidden)
        and float(hidden).is_integer())
    if isinstance(hidden, bool) or not whole or not 1 <= hidden <= MAX_HIDDEN:
        raise ConfigError(f"{name} must be a whole number from 1 to {MAX_HIDDEN} (the "
                          f"budget rnc.budgets.MAX_HIDDEN), got {hidden!r}")
    return int(hidden)


def check_whole(value: Any, name: str, low: int, high: int, budget: str) -> int:
    """``value`` as an int if it is a whole number from ``low`` to ``high``.

    Args:
        value: the number.
        name: how the caller calls it (an option or a field).
        low: the smallest accepted.
        high: the largest accepted (the budget).
        budget: the budget's name, for the message.

    Raises:
        ConfigError: naming the value and the range.
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not (
            low <= value <= high):
        raise ConfigError(f"{name} must be a whole number from {low} to {high} (the budget "
                          f"rnc.budgets.{budget}), got {value!r}")
    return int(value)


def run_steps(duration: float, dt: float, what: str = "the run") -> int:
    """The control steps of ``duration`` at ``dt`` (t = 0, dt, ..., t_f), within the budget.

    Args:
        duration: t_f [s].
        dt: the control period [s].
        what: what runs, for the message.

    Raises:
        ConfigError: either is not a finite number > 0, or more than :data:`MAX_STEPS`
            steps (naming both and what fits).
    """
    for name, value in (("duration", duration), ("dt", dt)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) or not (
                math.isfinite(value) and value > 0):
            raise ConfigError(f"{name} must be > 0 and finite [s], got {value}")
    ratio = float(duration) / float(dt)  # a Python float: inf, never an exception
    if not ratio <= MAX_STEPS:  # NaN and inf included
        raise ConfigError(
            f"{what} has {ratio:.3g} steps (duration {duration:g} s / dt {dt:g} s), more "
            f"than the budget of {MAX_STEPS:.0e} (rnc.budgets.MAX_STEPS): shorten --duration "
            f"to at most {MAX_STEPS * dt:.3g} s or lengthen --dt to at least "
            f"{duration / MAX_STEPS:.3g} s")
    return round(ratio) + 1


def check_design_steps(window: float, dt: float) -> None:
    """Refuse a gain design that would step its loop through more than the budget.

    Args:
        window: the time the design predicts the torques over [s] (the move and 2 s).
        dt: the control period [s].

    Raises:
        ConfigError: more than :data:`MAX_DESIGN_STEPS` periods.
    """
    periods = float(window) / float(dt)
    if not periods <= MAX_DESIGN_STEPS:
        raise ConfigError(
            f"the gain design steps its loop through {periods:.3g} periods ({window:g} s of "
            f"move and settling at dt {dt:g} s), more than the budget of "
            f"{MAX_DESIGN_STEPS:.0e} (rnc.budgets.MAX_DESIGN_STEPS): lengthen --dt to at "
            f"least {window / MAX_DESIGN_STEPS:.3g} s or shorten --move-time")


def check_workers(workers: Any, name: str = "workers") -> int:
    """``workers`` if it is a whole number from 1 to :func:`max_workers`.

    Raises:
        ConfigError: naming the value and the range.
    """
    return check_whole(workers, name, 1, max_workers(), "WORKERS_PER_CORE x the cores")


def max_workers() -> int:
    """:data:`WORKERS_PER_CORE` times the cores this process may use."""
    from ._platform import available_cores

    return WORKERS_PER_CORE * available_cores()


def check_map_runs(points: int, seeds: int) -> None:
    """Refuse a stability map of more than :data:`MAX_MAP_RUNS` runs (points x seeds).

    Raises:
        ConfigError: naming the count and the seeds that fit.
    """
    if points * seeds > MAX_MAP_RUNS:
        raise ConfigError(
            f"the map has {points} points x {seeds} seeds = {points * seeds} runs, more than "
            f"the budget of {MAX_MAP_RUNS} (rnc.budgets.MAX_MAP_RUNS): use --seeds "
            f"{max(1, MAX_MAP_RUNS // points)} or fewer points")


def check_card_runs(runs: int) -> None:
    """Refuse a robustness card of more than :data:`MAX_CARD_RUNS` runs.

    Raises:
        ConfigError: naming the count.
    """
    if runs > MAX_CARD_RUNS:
        raise ConfigError(
            f"the card plans up to {runs} runs, more than the budget of {MAX_CARD_RUNS} "
            "(rnc.budgets.MAX_CARD_RUNS): use fewer --seeds, --axes, --controllers or grid "
            "values")


# --------------------------------------------------------------------------------------
# The log.


def check_loop_states(states: int, what: str) -> None:
    """Refuse an extended loop of more than :data:`MAX_LOOP_STATES` states.

    Raises:
        ConfigError: naming the count, what makes it and the way out.
    """
    if states > MAX_LOOP_STATES:
        raise ConfigError(
            f"the extended model of {what} has {states} states, more than the budget of "
            f"{MAX_LOOP_STATES} (rnc.budgets.MAX_LOOP_STATES): use shorter delays or "
            "--model design")


def batch_bytes(arms: int, d: int, hidden: int, dt: float = 1e-3) -> float:
    """Memory a batch of ``arms`` arms of ``d`` joints and ``hidden`` neurons takes [bytes].

    Per arm: its blocks of torque and sensor noise, the law's arrays, and the log of a
    batch that keeps its metrics only (a block of :data:`LOG_BLOCK` steps with the metrics'
    temporaries, and the ring of the last second at period ``dt``). See :data:`MAX_BATCH_BYTES`.
    """
    from .sim.disturbances import NOISE_BLOCK
    from .sim.online import window_steps

    noise = 3 * NOISE_BLOCK * d
    block = (BLOCK_ARRAYS + METRICS_TEMPORARIES) * d + BLOCK_SERIES
    log = LOG_BLOCK * block + window_steps(dt) * (RING_ARRAYS * d + RING_SERIES)
    return arms * 8.0 * (noise + 18 * d * hidden + log)


def check_batch_memory(arms: int, d: int, hidden: int, budget: float = MAX_BATCH_BYTES,
                       dt: float = 1e-3) -> None:
    """Refuse a batch that would not fit the budget, before allocating it.

    Raises:
        ConfigError: naming the bytes, the budget and the batch size that fits.
    """
    need = batch_bytes(arms, d, hidden, dt)
    if need > budget:
        fits = max(1, int(budget // batch_bytes(1, d, hidden, dt)))
        raise ConfigError(
            f"a batch of {arms} arms x {d} joints, m = {hidden}, needs {bytes_text(need)}, "
            f"more than the budget of {bytes_text(budget)} (rnc.budgets.MAX_BATCH_BYTES): "
            f"use --batch-size {fits} or fewer")


def log_rows(steps: int, log_every: int = 1) -> int:
    """Rows a log of ``steps`` steps keeps: steps 0, N, 2N, ... and a spare for the last."""
    return -(-steps // log_every) + (log_every > 1)


def log_bytes(steps: int, d: int, dt: float, log_every: int = 1) -> float:
    """Memory a run's log takes [bytes]: its rows, its block and the metrics' ring.

    Args:
        steps: control steps of the run.
        d: joints.
        dt: control period [s] (the ring holds the last second).
        log_every: the log keeps every N-th step.
    """
    from .sim.online import window_steps

    block, ring = min(LOG_BLOCK, steps), min(steps, window_steps(dt))
    floats = (log_rows(steps, log_every) * (LOG_ARRAYS * d + LOG_SERIES)
              + block * (BLOCK_ARRAYS * d + BLOCK_SERIES)
              + ring * (RING_ARRAYS * d + RING_SERIES))
    return 8.0 * floats


def check_memory(steps: int, d: int, budget: float = MAX_LOG_BYTES, *, dt: float,
                 log_every: int = 1) -> None:
    """Refuse a run whose log would not fit the budget, before allocating it.

    Raises:
        ConfigError: naming the bytes, the budget and what to change: the smallest
            ``--log-every`` of 1, 2 or 5 times a power of ten that fits, if one does.
    """
    need = log_bytes(steps, d, dt, log_every)
    if need <= budget:
        return
    every = f", 1 in {log_every} logged" if log_every > 1 else ""
    head = (f"the run's log needs {need / 1e9:.1f} GB ({steps} steps x {d} joints{every}), "
            f"more than the budget of {budget / 1e9:.1f} GB (SimulationConfig.max_log_bytes)")
    fits = suggest_log_every(steps, d, dt, budget)
    if fits is None:
        raise ConfigError(
            f"{head}; even --log-every {steps} does not fit (the metrics keep the last "
            f"second at every step: {log_bytes(steps, d, dt, steps) / 1e9:.1f} GB at "
            f"dt = {dt:g} s): lengthen --dt")
    raise ConfigError(
        f"{head}; log every N-th step with --log-every {fits} (needs "
        f"{log_bytes(steps, d, dt, fits) / 1e9:.2g} GB; the metrics still cover every "
        "step), or shorten --duration or lengthen --dt")


def suggest_log_every(steps: int, d: int, dt: float, budget: float = MAX_LOG_BYTES
                      ) -> int | None:
    """The smallest ``log_every`` of 1, 2 or 5 times a power of ten whose log fits ``budget``.

    None if not even logging only the first and last steps fits.
    """
    if log_bytes(steps, d, dt, max(steps, 1)) > budget:
        return None
    scale = 1
    while True:
        for factor in (1, 2, 5):
            if log_bytes(steps, d, dt, factor * scale) <= budget:
                return factor * scale
        scale *= 10


def check_log_every(log_every: object) -> int:
    """``log_every`` if it is a whole number from 1 to :data:`MAX_STEPS`.

    A larger N logs what N = steps logs (the first and the last step).

    Raises:
        ConfigError: naming the value.
    """
    return check_whole(log_every, "log_every", 1, MAX_STEPS, "MAX_STEPS")


# --------------------------------------------------------------------------------------
# Wall time.


def _numpy_kernel() -> bool:
    """Whether the neural law runs on numpy (no numba, or the environment asks for it)."""
    import importlib.util

    return (os.environ.get("RNC_NEURAL_KERNEL") == "numpy"
            or importlib.util.find_spec("numba") is None)


def step_seconds(d: int, hidden: int, substeps: int = 1) -> float:
    """The single-arm closed loop's wall time per step [s] (see :data:`STEP_BASE`)."""
    seconds = STEP_BASE + STEP_PER_JOINT * d + STEP_PER_WEIGHT * d * hidden
    return seconds * (NUMPY_FACTOR if _numpy_kernel() else 1.0) + SUBSTEP_SECONDS * (
        substeps - 1)


def batch_step_seconds(d: int, hidden: int, arms: int) -> float:
    """The batched engine's wall time per step of ``arms`` arms [s] (:data:`BATCH_OVERHEAD`)."""
    per_arm = (BATCH_PER_JOINT * d + STEP_PER_WEIGHT * d * hidden
               + BATCH_OVERHEAD / math.sqrt(arms))
    return arms * per_arm * (NUMPY_FACTOR if _numpy_kernel() else 1.0)


def batches_seconds(steps: int, d: int, hidden: int, runs: int, batch_size: int) -> float:
    """Wall time of ``runs`` runs of ``steps`` steps in batches of ``batch_size`` [s]."""
    full, rest = divmod(runs, batch_size)
    seconds = full * batch_step_seconds(d, hidden, batch_size)
    if rest:
        seconds += batch_step_seconds(d, hidden, rest)
    return steps * seconds


def bytes_text(size: float) -> str:
    """``512 B``, ``8.0 MB``, ``2.4 TB``."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if size >= scale:
            return f"{size / scale:.1f} {unit}"
    return f"{size:.0f} B"


def duration_text(seconds: float) -> str:
    """``42 s``, ``3.5 min``, ``2.1 h`` or ``4.0 days``."""
    for unit, size in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= size:
            return f"{seconds / size:.1f} {unit}"
    return f"{seconds:.0f} s"


def check_wall_time(seconds: float, what: str, max_wall_time: float | None = MAX_WALL_TIME,
                    fits: str = "") -> None:
    """Say how long the work will take, and refuse it past ``max_wall_time``.

    Args:
        seconds: the estimate [s].
        what: the work and what the estimate counts, e.g. ``the run (9000001 steps x 3
            joints, m = 1)``.
        max_wall_time: the ceiling [s] (:data:`MAX_WALL_TIME`; ``math.inf``: none, the
            estimate is still printed); None: no check at all (the caller made it).
        fits: what to change to fit, for the message (e.g. ``or shorten --duration to
            3400 s``).

    Raises:
        ConfigError: the estimate exceeds ``max_wall_time``.
    """
    if max_wall_time is None:
        return
    head = f"{what} is estimated at {duration_text(seconds)} of wall time"
    if seconds > max_wall_time:
        raise ConfigError(
            f"{head}, more than the budget of {duration_text(max_wall_time)} "
            "(rnc.budgets.MAX_WALL_TIME, from the costs measured by scripts/step_cost.py): "
            f"pass --yes to run it anyway{', ' + fits if fits else ''}")
    if seconds > NOTICE_SECONDS:
        print(f"rnc: {head} (from the costs measured by scripts/step_cost.py)",
              file=sys.stderr, flush=True)


# --------------------------------------------------------------------------------------
# Files.


def check_npz(path: str | Path, budget: float = MAX_RUN_FILE_BYTES,
              handle: Any = None) -> None:
    """Refuse an ``.npz`` whose arrays would take more than ``budget`` bytes, before inflating.

    ``handle``: the file already opened (a checked regular file), read from its start;
    None opens ``path``.

    Reads only the zip's directory and each member's ``.npy`` header: the member's
    declared uncompressed size (which bounds what inflating it yields) and the shape and
    dtype its header claims, each and in total.

    Raises:
        RunFileError: a member over the budget, a header that does not parse, or a
            header that claims more data than its member holds.
    """
    from numpy.lib import format as npy

    path = Path(path)
    total = 0
    try:
        with zipfile.ZipFile(path if handle is None else handle) as archive:
            for info in archive.infolist():
                total += _member_bytes(archive, info, budget, npy, path)
                if total > budget:
                    raise RunFileError(
                        f"{path}: its arrays take more than {bytes_text(budget)}, the budget "
                        "of a run file (rnc.budgets.MAX_RUN_FILE_BYTES)")
    except RunFileError:
        raise
    except (zipfile.BadZipFile, zlib.error, OSError, EOFError, ValueError, KeyError,
            NotImplementedError, RuntimeError) as error:  # zipfile's words for a bad file
        raise RunFileError(f"{path}: not a run file written by rnc ({error})") from error


def _member_bytes(archive: zipfile.ZipFile, info: zipfile.ZipInfo, budget: float,
                  npy: Any, path: Path) -> int:
    """The bytes one member's array claims, checked against its size and the budget."""
    where = f"{path}: {info.filename}"  # the archive's own name is a descriptor's number
    if info.file_size > budget:
        raise RunFileError(f"{where} inflates to {bytes_text(info.file_size)}, more than "
                           f"the budget of {bytes_text(budget)} of a run file "
                           "(rnc.budgets.MAX_RUN_FILE_BYTES)")
    with archive.open(info) as member:
        version = npy.read_magic(member)
        if version == (1, 0):
            shape, _, dtype = npy.read_array_header_1_0(member)
        elif version in ((2, 0), (3, 0)):
            shape, _, dtype = npy.read_array_header_2_0(member)
        else:
            raise RunFileError(f"{where}: unknown .npy version {version}")
        header = member.tell()
    if dtype.hasobject:
        raise RunFileError(f"{where}: holds Python objects, which a run file never does")
    claimed = math.prod(shape) * dtype.itemsize
    if claimed > info.file_size - header:
        raise RunFileError(f"{where}: its header claims {bytes_text(claimed)} ({shape} "
                           f"{dtype}), more than the {bytes_text(info.file_size - header)} "
                           "it holds")
    return claimed


def check_page_meshes(meshes: Iterable[tuple[str | Path, Any]],
                      budget: float = MAX_PAGE_MESH_BYTES) -> int:
    """The bytes of mesh files a page embeds; refused past ``budget``.

    Args:
        meshes: (file, scale) of every visual drawing a mesh. The page holds one copy of
            each file at each scale, however many visuals draw it
            (:mod:`rnc.viz._replay_meshes`), and so counts it once.
        budget: the most bytes [bytes].

    Raises:
        ConfigError: naming the total, the budget and the largest files.
    """
    copies: dict[tuple[str, tuple[float, ...]], int] = {}
    for path, scale in meshes:
        real = os.path.realpath(path)
        key = (real, tuple(float(x) for x in scale))
        if key not in copies and os.path.isfile(real):
            copies[key] = os.path.getsize(real)
    total = sum(copies.values())
    if total > budget:
        largest = sorted(copies.items(), key=lambda item: -item[1])[:3]
        raise ConfigError(
            f"the replay's meshes take {total / 1e6:.1f} MB ({len(copies)} files at the "
            "scales drawn, each once however many visuals draw it; largest: "
            + ", ".join(f"{Path(p).name} {size / 1e6:.1f} MB" for (p, _), size in largest)
            + f"), more than the budget of {budget / 1e6:.0f} MB a page "
            "(rnc.budgets.MAX_PAGE_MESH_BYTES): simplify the meshes")
    return total
