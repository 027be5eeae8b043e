"""Running a sweep: each batch through the run pipeline, here, in processes or on Dask."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from .._io import jsonable, write_json
from ..catalog import load_robot
from ..controllers import get_controller
from ..metrics import scalar_metrics
from ..runs import execute, execute_batch
from .results import COLUMNS, append_rows, read_rows, summarise
from .spec import Job, SweepSpec, plan, run_spec


def run_job(job: Job) -> list[dict[str, Any]]:
    """Run one batch; returns its rows (executed in a worker process or on Dask)."""
    spec = job.spec
    robot = load_robot(spec.robot)
    specs = [run_spec(spec, robot, setting, seed) for _, setting, seed in job.runs]
    if get_controller(specs[0].controller).batchable:
        metrics = execute_batch(robot, specs).rows()
    else:
        metrics = [scalar_metrics(execute(robot, s).summary) for s in specs]
    rows = []
    for (rid, setting, seed), metric in zip(job.runs, metrics, strict=True):
        row = {"run_id": rid, "robot": spec.robot, **setting, "seed": seed}
        row.update({k: metric[k] for k in COLUMNS if k in metric})
        rows.append(row)
    return rows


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
        append_rows(rows_path, rows)
        if progress:
            progress(count, total)
    rows = read_rows(rows_path)
    write_json(out / "summary.json", {"spec": jsonable(asdict(spec)),
                                      "settings": summarise(rows)})
    return rows


def _execute(jobs: Sequence[Job], workers: int, scheduler: Any) -> Iterable[list[dict]]:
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


