"""rnc sweep: rows, summary, resume, local workers and a Dask LocalCluster."""

import csv

import pytest

from rnc.cli import main
from rnc.sweep import SweepSpec, plan, read_rows, run_sweep

TINY = dict(robot="table1", seeds=2, duration=0.3, noise=(1.0, 5.0), payload=(0.0, 3.0),
            batch_size=3)


def _key(rows):
    return sorted((row["run_id"], row["max_final_error_rad"], row["diverged"]) for row in rows)


def test_workers_and_dask_give_the_same_rows(tmp_path):
    spec = SweepSpec(**TINY)
    serial = run_sweep(spec, tmp_path / "serial")
    assert len(serial) == 8
    pooled = run_sweep(spec, tmp_path / "pooled", workers=2)
    assert _key(pooled) == _key(serial)
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        on_dask = run_sweep(spec, tmp_path / "dask", scheduler=client)
    assert _key(on_dask) == _key(serial)


def test_interrupted_sweep_resumes_without_recomputing(tmp_path, monkeypatch):
    import rnc.sweep.execute as sweep

    spec = SweepSpec(**TINY)
    calls = []
    original = sweep.run_job

    def flaky(job):
        calls.append(len(job.runs))
        if len(calls) == 2:
            raise KeyboardInterrupt
        return original(job)

    monkeypatch.setattr(sweep, "run_job", flaky)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, tmp_path)
    first = read_rows(tmp_path / "runs.csv")
    assert 0 < len(first) < 8
    done = {row["run_id"] for row in first}
    remaining = plan(spec, done)
    assert sum(len(job.runs) for job in remaining) == 8 - len(first)
    monkeypatch.setattr(sweep, "run_job", original)
    rows = run_sweep(spec, tmp_path)
    assert len(rows) == 8 and len({row["run_id"] for row in rows}) == 8
    assert {row["run_id"] for row in rows} >= done


def test_cli_sweep_from_toml(tmp_path, capsys):
    config = tmp_path / "study.toml"
    config.write_text('[sweep]\nrobot = "table1"\nseeds = 2\nduration = 0.3\n'
                      'noise = [1.0]\ncontroller = ["nc", "pd"]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(config), "--out", str(out), "--quiet"]) == 0
    with (out / "runs.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert {row["controller"] for row in rows} == {"nc", "pd"} and len(rows) == 4
    assert (out / "summary.json").exists() and (out / "sweep.png").exists()
    assert "success" in capsys.readouterr().out


def test_bad_sweep_file_is_a_user_error(tmp_path, capsys):
    config = tmp_path / "bad.toml"
    config.write_text("[sweep]\nrobots = 3\n")
    assert main(["sweep", str(config), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert "unknown keys ['robots']" in capsys.readouterr().err
