"""Experiments: the paper's tables and figures as data, run on local cores or Dask.

``uavsense experiment table1`` runs a built-in experiment (a TOML file beside this
module: a grid of mission keys × seeds, and the paper's values); ``uavsense experiment
FILE`` runs one of yours; ``uavsense experiment MISSION --vary planner.kind=ig,sweep``
sweeps a mission file. Each run goes to its own run folder; ``runs.csv``,
``table.csv`` and ``table.md`` are kept up to date as runs finish, and a named
experiment ends with ``REPORT.md`` (docs/experiments.md). A crash or Ctrl-C keeps the
finished runs; ``--resume`` runs only the missing ones.
"""

from __future__ import annotations

import json
import os
import shlex
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from missions import atomic
from missions.config import MissionError, Override, format_override, load_mission
from missions.experiments.executors import Pool, open_pool
from missions.experiments.runner import Progress, RunResult, run_tasks
from missions.experiments.spec import (
    BUILTIN_DIR,
    ExperimentSpec,
    builtin_names,
    find_experiment,
    is_experiment_file,
    load_experiment,
)
from missions.experiments.tables import aggregate
from missions.experiments.tasks import (
    Condition,
    Task,
    condition_order,
    conditions_from_vary,
    plan_runs,
    vary_runs,
)
from missions.run_folder import prepare_out_dir
from missions.signals import StopSignals

__all__ = [
    "Condition",
    "ExperimentSpec",
    "Pool",
    "Progress",
    "RunResult",
    "Task",
    "builtin_names",
    "conditions_from_vary",
    "find_experiment",
    "is_experiment_file",
    "load_experiment",
    "open_pool",
    "plan_runs",
    "run_experiment",
    "run_spec",
]


def _prepare(out: Path, *, overwrite: bool, resume: bool) -> None:
    if resume:
        out.mkdir(parents=True, exist_ok=True)
    else:
        prepare_out_dir(out, overwrite=overwrite)


def _write_experiment_json(out: Path, facts: dict[str, Any]) -> None:
    """``experiment.json``: what was asked (docs/run-folder.md §11.2), whole or absent."""
    atomic.write_text(out / "experiment.json", json.dumps(facts, indent=2) + "\n")


def run_experiment(
    config: str | Path,
    out: Path,
    *,
    vary: Sequence[str] = (),
    seeds: int = 5,
    base_overrides: Sequence[Override | str] = (),
    jobs: int | None = None,
    scheduler: str | None = None,
    plots: bool = False,
    overwrite: bool = False,
    resume: bool = False,
    progress: Progress | None = None,
    stop: StopSignals | None = None,
) -> list[dict[str, Any]]:
    """Sweep a mission file: every ``--vary`` condition × seed; returns the
    per-condition table (mean and std over seeds).

    Every condition is validated before any run starts, so a bad ``--vary`` value
    fails at once with the key it names. A stop requested through ``stop`` ends the
    sweep (KeyboardInterrupt) with the finished runs in the tables.
    """
    conditions = conditions_from_vary(vary)
    tasks = vary_runs(Path(config), conditions, seeds=seeds, base_overrides=base_overrides)
    seed0 = load_mission(config, list(base_overrides)).mission.seed
    _prepare(out, overwrite=overwrite, resume=resume)
    _write_experiment_json(
        out,
        {
            "config": str(Path(config).resolve()),
            "vary": list(vary),
            "seeds": seeds,
            "seed0": seed0,
            "overrides": [format_override(o) for o in base_overrides],
            "conditions": [c.label for c in conditions],
        },
    )
    with open_pool(jobs, scheduler) as pool:
        rows = run_tasks(pool, tasks, out, resume=resume, plots=plots, progress=progress, stop=stop)
    return aggregate(rows.get("", []), [c.label for c in conditions])


def run_spec(
    spec: ExperimentSpec,
    out: Path,
    *,
    seeds: int | None = None,
    first_seed: int | None = None,
    base_overrides: Sequence[Override | str] = (),
    workers: int | None = None,
    scheduler: str | None = None,
    plots: bool = False,
    overwrite: bool = False,
    resume: bool = False,
    report: bool = True,
    progress: Progress | None = None,
    stop: StopSignals | None = None,
) -> dict[str, list[dict[str, Any]]]:
    """Run a named experiment (and, with ``report``, write ``REPORT.md``); returns each
    (included) experiment's rows. Runs of several experiments share one pool."""
    tasks = plan_runs(spec, seeds=seeds, first_seed=first_seed, base_overrides=base_overrides)
    if not tasks and not any(leaf.report == "sensing" for leaf in spec.leaves()):
        raise MissionError(f"experiment {spec.name}: it has no runs")
    _prepare(out, overwrite=overwrite, resume=resume)
    _write_experiment_json(
        out,
        {
            "experiment": spec.name,
            "file": str(spec.path),
            "seeds": seeds or {leaf.name: leaf.seeds for leaf in spec.leaves()},
            "first_seed": first_seed,
            "overrides": [format_override(o) for o in base_overrides],
            "scheduler": scheduler or "local processes",
            "conditions": condition_order(tasks),
        },
    )
    rows: dict[str, list[dict[str, Any]]] = {}
    t0 = time.perf_counter()
    where = "local processes"
    if tasks:
        with open_pool(workers, scheduler) as pool:
            where = f"{pool.workers} {'Dask' if pool.kind == 'dask' else 'local'} workers"
            rows = run_tasks(
                pool, tasks, out, resume=resume, plots=plots, progress=progress, stop=stop
            )
    if report:
        from missions.experiments.report import write_report  # matplotlib only here

        cores = os.cpu_count() or 1

        runs_s = time.perf_counter() - t0
        write_report(
            spec,
            out,
            tasks,
            command=_command(spec, out, seeds, first_seed, base_overrides),
            facts=[
                f"{len(tasks)} runs on {where}; this invocation took {runs_s:.0f} s "
                "for its runs (resumed runs cost nothing)."
            ],
            # On this machine's cores, as many as ran the runs (a cluster's cores are
            # not this process's to use).
            workers=min(workers or cores, cores),
        )
    return rows


def _command(
    spec: ExperimentSpec,
    out: Path,
    seeds: int | None,
    first_seed: int | None,
    overrides: Sequence[Override | str],
) -> str:
    """The command line that runs ``spec`` with these settings again."""
    parts = [
        "uavsense experiment",
        spec.name if spec.path.parent == BUILTIN_DIR else str(spec.path),
    ]
    if seeds is not None:
        parts.append(f"--seeds {seeds}")
    if first_seed is not None:
        parts.append(f"--seed {first_seed}")
    parts += [shlex.quote(f"--set={format_override(o)}") for o in overrides]
    parts.append(f"--out {shlex.quote(str(out))}")
    return " ".join(parts)
