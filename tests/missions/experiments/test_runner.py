"""Running an experiment: the executors agree, and --resume runs only what is missing."""

import csv

import pytest

from missions.experiments import load_experiment, run_spec

# Timing varies run to run; everything else must be equal.
VOLATILE = {"ms_per_step", "ms_per_step_std", "run_dir"}


def _table(path):
    with open(path, newline="", encoding="utf-8") as fh:
        return [{k: v for k, v in row.items() if k not in VOLATILE} for row in csv.DictReader(fh)]


def test_local_processes_and_a_dask_local_cluster_give_identical_results(tiny_experiment, tmp_path):
    spec = load_experiment(tiny_experiment())
    local = run_spec(spec, tmp_path / "local", workers=2, report=False)
    dask = run_spec(spec, tmp_path / "dask", workers=2, scheduler="local", report=False)
    assert len(local[""]) == len(dask[""]) == 4  # 2 conditions × 2 seeds

    def key(rows):
        # repr: NaN (no misalignment for one UAV) equals itself, floats exactly.
        return {
            (r["condition"], r["seed"]): {k: repr(v) for k, v in r.items() if k not in VOLATILE}
            for r in rows
        }

    assert key(local[""]) == key(dask[""])
    assert _table(tmp_path / "local" / "table.csv") == _table(tmp_path / "dask" / "table.csv")
    # The conditions differ from each other: the comparison is not vacuous.
    mses = {r["condition"]: r["mse"] for r in local[""]}
    assert mses["small/kind-ig"] != mses["small/kind-random"]


def test_resume_runs_only_the_missing_runs_and_ends_with_the_same_table(tiny_experiment, tmp_path):
    spec = load_experiment(tiny_experiment(seeds=3))
    whole = tmp_path / "whole"
    run_spec(spec, whole, workers=1, report=False)

    cut = tmp_path / "cut"
    heard = []

    def interrupt_after_two(result, done, total):
        heard.append(result)
        if len(heard) == 2:
            raise KeyboardInterrupt  # as a Ctrl-C between two runs

    with pytest.raises(KeyboardInterrupt):
        run_spec(spec, cut, workers=1, report=False, progress=interrupt_after_two)
    finished = {(r.task.condition, r.task.seed) for r in heard}
    assert len(list(cut.glob("small/*/seed*/summary.json"))) >= 2

    again = []
    run_spec(
        spec, cut, workers=1, resume=True, report=False,
        progress=lambda result, done, total: again.append(result),
    )  # fmt: skip
    resumed = {(r.task.condition, r.task.seed) for r in again if r.resumed}
    ran = {(r.task.condition, r.task.seed) for r in again if not r.resumed}
    assert resumed == finished  # the two finished runs were read back, not run
    assert len(ran) == 6 - len(finished) and not ran & resumed
    assert _table(cut / "table.csv") == _table(whole / "table.csv")
    assert _table(cut / "runs.csv") == _table(whole / "runs.csv")


def test_resume_reruns_a_run_whose_config_changed_or_that_was_interrupted(
    tiny_experiment, tmp_path
):
    import json

    spec = load_experiment(tiny_experiment(seeds=1))
    out = tmp_path / "exp"
    run_spec(spec, out, workers=1, report=False)
    summary = out / "small" / "kind-ig" / "seed0" / "summary.json"
    data = json.loads(summary.read_text())
    summary.write_text(json.dumps({**data, "interrupted": True}))

    again = []
    run_spec(
        spec, out, workers=1, resume=True, report=False,
        progress=lambda result, done, total: again.append(result),
    )  # fmt: skip
    assert {(r.task.condition, r.resumed) for r in again} == {
        ("small/kind-ig", False),
        ("small/kind-random", True),
    }
    # Another --set changes every run's resolved config: nothing is read back.
    again.clear()
    run_spec(
        spec, out, workers=1, resume=True, report=False, base_overrides=["sensor.b=0.02"],
        progress=lambda result, done, total: again.append(result),
    )  # fmt: skip
    assert [r.resumed for r in again] == [False, False]


def test_a_fresh_experiment_refuses_a_folder_with_results_unless_resumed(tiny_experiment, tmp_path):
    from missions.config import MissionError

    spec = load_experiment(tiny_experiment(seeds=1))
    out = tmp_path / "exp"
    run_spec(spec, out, workers=1, report=False)
    with pytest.raises(MissionError, match="not empty"):
        run_spec(spec, out, workers=1, report=False)


def test_a_stop_during_a_dask_experiment_keeps_the_finished_runs(tiny_experiment, tmp_path):
    import distributed

    spec = load_experiment(tiny_experiment(seeds=3))
    out = tmp_path / "dask"
    heard = []

    def interrupt_after_one(result, done, total):
        heard.append(result)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_spec(spec, out, workers=2, scheduler="local", report=False,
                 progress=interrupt_after_one)  # fmt: skip
    rows = _table(out / "runs.csv")
    assert [(r["condition"], r["seed"]) for r in rows] == [
        (heard[0].task.condition, str(heard[0].task.seed))
    ]
    # The cluster is gone: nothing of it is left running in this process.
    with pytest.raises(ValueError, match="No global client"):
        distributed.get_client()


def test_dask_local_workers_are_set_up_for_our_runs():
    # Dask's nannies set MALLOC_TRIM_THRESHOLD_, which makes glibc map and unmap every
    # map-sized temporary: team runs twice as slow. Our LocalCluster unsets it. Its
    # workers' profiler and monitors made a run's decision loop 11-25 % slower: off,
    # and at 1-5 s.
    import os

    import dask

    from missions.experiments import open_pool
    from missions.experiments.executors import QUIET_WORKERS

    def periodic_ms():  # in the worker (a local function: Dask sends it by value)
        import distributed

        return {k: c.callback_time for k, c in distributed.get_worker().periodic_callbacks.items()}

    with open_pool(1, "local") as pool:
        got = pool.executor.submit(os.environ.get, "MALLOC_TRIM_THRESHOLD_").result()
        threads = pool.executor.submit(os.environ.get, "OMP_NUM_THREADS").result()
        worker = pool.executor.submit(periodic_ms).result()
    assert got is None and threads == "1"
    assert "monitor" in worker and "memory_monitor" in worker  # the names are Dask's
    assert not any("profile" in name for name in worker)
    assert worker["monitor"] >= 5000 and worker["memory_monitor"] >= 1000 and worker["tick"] >= 1000
    # Every setting is one Dask has (a misspelt key would be taken and do nothing).
    for key in QUIET_WORKERS:
        if ".pre-spawn-environ." not in key:
            dask.config.get(key)  # KeyError if not


def test_the_tables_do_not_depend_on_the_order_runs_finish_in():
    from missions.experiments.tables import METRICS, aggregate

    rows = [
        {"condition": "c", "seed": s, **{m: v for m in METRICS}}
        for s, v in enumerate([0.1, 0.2, 0.7])
    ]
    forward = aggregate(rows, ["c"])
    backward = aggregate(rows[::-1], ["c"])
    # 0.1 + 0.2 + 0.7 and 0.7 + 0.2 + 0.1 differ in the last bit.
    assert (0.1 + 0.2 + 0.7) != (0.7 + 0.2 + 0.1)
    assert repr(forward) == repr(backward)


def test_slow_tables_are_rewritten_less_often(monkeypatch, tmp_path):
    import time
    from pathlib import Path

    from missions.experiments import runner
    from missions.experiments.tasks import Task

    writes = []

    def slow_write(folder, rows, order):
        writes.append(len(rows))
        time.sleep(0.02)

    monkeypatch.setattr(runner, "write_tables", slow_write)
    monkeypatch.setattr(runner, "_TABLES_EVERY_S", 0.0)  # else: after every run
    task = Task("", "c", 0, None, Path("c/seed0"))  # the config is not read
    tables = runner._Tables(tmp_path, [task])
    for _ in range(30):
        tables.add(task, {"mse": 0.1})
    # The first rewrite took 20 ms: the next waits at least 50 times as long.
    assert writes == [1]
    tables.flush()
    assert writes == [1, 30]
