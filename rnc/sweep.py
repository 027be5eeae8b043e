"""Monte Carlo studies: grids and random draws of settings, run in batches, resumable.

A study is a :class:`SweepSpec` (from a TOML file or flags): a grid over noise amplitude,
payload, gains, control period, hidden size and controller, optional random draws of noise
and payload, and a number of seeds per setting. Neural-controller runs that share a control
period, hidden size and gains go through :func:`rnc.batch.run_batch` together; baseline
controllers run one by one through :func:`rnc.runs.execute`. Every finished batch appends
its rows to ``runs.csv`` at once (flushed and synced), so an interrupted sweep resumes from
the rows already written. Batches can run in local processes (``workers``) or on a Dask
cluster (``scheduler``).
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import ConfigError

COLUMNS = ("run_id", "robot", "controller", "gains", "dt", "hidden", "noise", "payload",
           "seed", "diverged", "stop_reason", "max_final_error_rad", "rms_error_rad",
           "rms_error_last_second_rad", "settling_time_s", "effort_rms_N_m")
SETTING_KEYS = ("controller", "gains", "dt", "hidden", "noise", "payload")


@dataclass(frozen=True)
class SweepSpec:
    """What a study runs.

    Attributes:
        robot: arm name (``rnc robots``).
        seeds: runs per setting (seeds 0 .. seeds - 1).
        duration: t_f of every run [s].
        noise: torque-noise amplitudes A_WN [N m] (grid).
        payload: masses of ``payload_link`` from t_f / 10 on [kg]; 0 means no change.
        payload_link: the link whose mass changes (default: the last link with mass).
        gains: ``auto``, ``model`` or ``paper`` (grid).
        dt: control periods [s] (grid).
        hidden: hidden neuron counts (grid); 0 means the gain design's choice.
        controller: ``nc``, ``pd``, ``pdg``, ``ctc`` (grid).
        random_draws: extra settings drawn at random (uniform in the ranges below).
        noise_range: range of random noise amplitudes [N m].
        payload_range: range of random payload masses [kg].
        random_seed: seed of the random draws.
        batch_size: members per batch.
    """

    robot: str = "table1"
    seeds: int = 4
    duration: float = 10.0
    noise: tuple[float, ...] = (1.0,)
    payload: tuple[float, ...] = (0.0,)
    payload_link: str | None = None
    gains: tuple[str, ...] = ("auto",)
    dt: tuple[float, ...] = (1e-3,)
    hidden: tuple[int, ...] = (0,)
    controller: tuple[str, ...] = ("nc",)
    random_draws: int = 0
    noise_range: tuple[float, float] = (0.0, 5.0)
    payload_range: tuple[float, float] = (0.5, 3.0)
    random_seed: int = 0
    batch_size: int = 256

    def __post_init__(self) -> None:
        if self.seeds < 1 or self.batch_size < 1:
            raise ConfigError("seeds and batch_size must be >= 1")
        for controller in self.controller:
            if controller not in ("nc", "pd", "pdg", "ctc"):
                raise ConfigError(f"unknown controller {controller!r}; valid: nc, pd, pdg, ctc")

    @classmethod
    def from_toml(cls, path: str | Path, **overrides: Any) -> SweepSpec:
        """Read a ``[sweep]`` table (or the top level) of a TOML file."""
        try:
            import tomllib
        except ModuleNotFoundError:  # Python 3.10
            import tomli as tomllib  # type: ignore[no-redef]
        path = Path(path)
        if not path.is_file():
            raise ConfigError(f"no such sweep file: {path}")
        try:
            data = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as error:
            raise ConfigError(f"{path}: not valid TOML ({error})") from error
        data = data.get("sweep", data)
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ConfigError(f"{path}: unknown keys {sorted(unknown)}; valid keys: "
                              + ", ".join(sorted(known)))
        values: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v
                                  for k, v in data.items()}
        values.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**values)

    def settings(self) -> list[dict[str, Any]]:
        """Every setting: the grid, then the random draws."""
        grid = [dict(zip(SETTING_KEYS, values, strict=True)) for values in itertools.product(
            self.controller, self.gains, self.dt, self.hidden, self.noise, self.payload)]
        rng = np.random.default_rng(self.random_seed)
        for _ in range(self.random_draws):
            grid.append(dict(controller=self.controller[0], gains=self.gains[0],
                             dt=self.dt[0], hidden=self.hidden[0],
                             noise=float(rng.uniform(*self.noise_range)),
                             payload=float(rng.uniform(*self.payload_range))))
        return grid


@dataclass(frozen=True)
class _Job:
    """One batch of runs: settings that can share a batch, with their seeds."""

    spec: SweepSpec
    runs: tuple[tuple[str, dict[str, Any], int], ...] = field(default_factory=tuple)


def run_id(spec: SweepSpec, setting: dict[str, Any], seed: int) -> str:
    """A stable identifier of one run (what resuming matches on)."""
    text = json.dumps([spec.robot, spec.duration, spec.payload_link, setting, seed],
                      sort_keys=True)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def plan(spec: SweepSpec, done: set[str]) -> list[_Job]:
    """The batches still to run, skipping ``done`` run ids."""
    groups: dict[tuple[Any, ...], list[tuple[str, dict[str, Any], int]]] = {}
    for setting in spec.settings():
        for seed in range(spec.seeds):
            rid = run_id(spec, setting, seed)
            if rid in done:
                continue
            key: tuple[Any, ...] = ("single", rid)
            if setting["controller"] == "nc":
                key = ("nc", setting["gains"], setting["dt"], setting["hidden"])
            groups.setdefault(key, []).append((rid, setting, seed))
    jobs = []
    for runs in groups.values():
        for start in range(0, len(runs), spec.batch_size):
            jobs.append(_Job(spec, tuple(runs[start:start + spec.batch_size])))
    return jobs


def run_job(job: _Job) -> list[dict[str, Any]]:
    """Run one batch; returns its rows (executed in a worker process or on Dask)."""
    from .batch import BatchMember, run_batch
    from .catalog import load_robot
    from .disturbances import LoadChange
    from .identification import identify_inertia
    from .plant import Plant, PlantConfig
    from .runs import RunSpec, default_q0, default_qref, execute, mass_matrix, scalar_metrics
    from .scenarios import seeds as derive
    from .tuning import DesignOptions, design_gains, paper_design

    spec = job.spec
    robot = load_robot(spec.robot)
    link = spec.payload_link or next(
        name for name in reversed(robot.link_names) if robot.link_mass(name) > 0)
    q0 = default_q0(robot)
    q_ref = default_qref(robot, q0)
    if robot.name == "table1":
        from .scenarios import PAPER_Q0, PAPER_QREF

        q0, q_ref = np.asarray(PAPER_Q0), np.asarray(PAPER_QREF)

    def loads(setting: dict[str, Any]) -> tuple[Any, ...]:
        if setting["payload"] > 0:
            return (LoadChange(link, setting["payload"], spec.duration / 10),)
        return ()

    first = job.runs[0][1]
    rows = []
    if first["controller"] == "nc":
        dt, hidden = first["dt"], first["hidden"]
        options = DesignOptions(hidden=hidden or None)
        if first["gains"] == "paper":
            design = paper_design(robot.nv, dt)
        elif first["gains"] == "model":
            design = design_gains(mass_matrix(robot, q0), dt, options=options,
                                  source="model (Pinocchio mass matrix)")
        else:  # model-free, as rnc run --gains auto
            estimate = identify_inertia(Plant(robot, PlantConfig(dt=dt), q0=q0))
            design = design_gains(estimate.inertia, dt, options=options,
                                  source="identified (torque pulses)")
        neural = design.neural if not hidden else replace(design.neural, hidden=hidden)
        members = []
        for _, setting, seed in job.runs:
            noise_seed, weight_seed = derive(seed)
            members.append(BatchMember(
                tuple(q0), tuple(q_ref), replace(neural, seed=weight_seed),
                noise=setting["noise"], noise_seed=noise_seed, loads=loads(setting)))
        # The catalog's robot carries its gravity (the paper's for table1).
        result = run_batch(robot, members, duration=spec.duration, dt=dt)
        metrics = result.rows()
    else:
        metrics = []
        for _, setting, seed in job.runs:
            summary = execute(robot, RunSpec(
                controller=setting["controller"], q0=tuple(q0), q_ref=tuple(q_ref),
                duration=spec.duration, dt=setting["dt"], noise=setting["noise"],
                loads=loads(setting), gains=setting["gains"], seed=seed)).summary
            metrics.append(scalar_metrics(summary))
    for (rid, setting, seed), metric in zip(job.runs, metrics, strict=True):
        row = {"run_id": rid, "robot": spec.robot, **setting, "seed": seed}
        row.update({k: metric[k] for k in COLUMNS if k in metric})
        rows.append(row)
    return rows


def read_rows(path: Path) -> list[dict[str, Any]]:
    """Rows already in ``runs.csv`` (incomplete last lines are ignored)."""
    if not path.exists():
        return []
    with path.open(newline="") as handle:
        return [row for row in csv.DictReader(handle)
                if row.get("run_id") and row.get("effort_rms_N_m") is not None]


def _append(path: Path, rows: Iterable[dict[str, Any]]) -> None:
    new = not path.exists() or path.stat().st_size == 0
    with path.open("a", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(COLUMNS), extrasaction="ignore")
        if new:
            writer.writeheader()
        writer.writerows(rows)
        handle.flush()
        os.fsync(handle.fileno())


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run (or resume) the study into ``out``; returns every row, old and new.

    Args:
        spec: the study.
        out: folder for ``runs.csv``, ``summary.json`` and ``sweep.png``.
        workers: local worker processes (1: in this process).
        scheduler: address of a Dask scheduler (``tcp://host:port``), or a
            ``distributed.Client``; overrides ``workers``.
        progress: called with (batches done, batches in all) after each batch.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows_path = out / "runs.csv"
    done_rows = read_rows(rows_path)
    jobs = plan(spec, {row["run_id"] for row in done_rows})
    total = len(jobs)
    if progress:
        progress(0, total)
    for count, rows in enumerate(_execute(jobs, workers, scheduler), start=1):
        _append(rows_path, rows)
        if progress:
            progress(count, total)
    rows = read_rows(rows_path)
    from ._io import jsonable, write_json

    write_json(out / "summary.json", {"spec": jsonable(asdict(spec)),
                                      "settings": summarise(rows)})
    return rows


def _execute(jobs: Sequence[_Job], workers: int, scheduler: Any) -> Iterable[list[dict]]:
    if not jobs:
        return
    if scheduler is not None:
        from distributed import Client, as_completed

        client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
        try:
            remote = client.map(run_job, list(jobs), pure=False)
            for done in as_completed(remote):
                yield done.result()
        finally:
            if client is not scheduler:
                client.close()
        return
    if workers <= 1:
        for job in jobs:
            yield run_job(job)
        return
    import concurrent.futures
    import multiprocessing

    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(workers, mp_context=context) as pool:
        local = [pool.submit(run_job, job) for job in jobs]
        for finished in concurrent.futures.as_completed(local):
            yield finished.result()


def summarise(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per setting: success rate and the distribution of final error, settling, effort."""
    groups: dict[tuple[str, ...], list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(tuple(str(row[k]) for k in SETTING_KEYS), []).append(row)
    out = []
    for key, members in sorted(groups.items()):
        ok = [r for r in members if str(r["diverged"]) in ("False", "false", "0")]
        errors = np.array([float(r["max_final_error_rad"]) for r in ok]) if ok else np.array([])
        settling = [float(r["settling_time_s"]) for r in ok if r["settling_time_s"] not in
                    ("", None, "None")]
        effort = [float(r["effort_rms_N_m"]) for r in ok]

        def stats(values: Sequence[float] | np.ndarray) -> dict[str, float] | None:
            if len(values) == 0:
                return None
            array = np.asarray(values, dtype=float)
            return {"median": float(np.median(array)), "p90": float(np.percentile(array, 90)),
                    "max": float(array.max())}

        out.append({**dict(zip(SETTING_KEYS, key, strict=True)), "runs": len(members),
                    "success_rate": len(ok) / len(members),
                    "final_error_rad": stats(errors), "settling_time_s": stats(settling),
                    "effort_rms_N_m": stats(effort)})
    return out


def plot_sweep(summary: Sequence[dict[str, Any]], rows: Sequence[dict[str, Any]]) -> Any:
    """Success rate and final-error distribution per setting."""
    from matplotlib.figure import Figure

    labels = [", ".join(f"{k}={s[k]}" for k in SETTING_KEYS) for s in summary]
    fig = Figure(figsize=(max(6.0, 0.6 * len(summary) + 3), 7.0), layout="constrained")
    ax_rate, ax_error = fig.subplots(2, 1, sharex=True)
    positions = np.arange(len(summary))
    ax_rate.bar(positions, [s["success_rate"] for s in summary], color="C0")
    ax_rate.set_ylabel("success rate")
    ax_rate.set_ylim(0, 1.05)
    data = []
    for s in summary:
        key = tuple(str(s[k]) for k in SETTING_KEYS)
        data.append([float(r["max_final_error_rad"]) for r in rows
                     if tuple(str(r[k]) for k in SETTING_KEYS) == key
                     and str(r["diverged"]) in ("False", "false", "0")] or [np.nan])
    ax_error.boxplot(data, positions=positions)
    ax_error.set_yscale("log")
    ax_error.set_ylabel("max final error [rad]")
    ax_error.set_xticks(positions, labels, rotation=60, ha="right", fontsize="x-small")
    for ax in (ax_rate, ax_error):
        ax.grid(True, alpha=0.3)
    return fig
