"""Run an experiment's tasks on a pool; results stream back into the tables.

At most as many runs as the pool has workers are in flight, so a stop leaves no run
queued behind them. With ``resume``, a run whose folder already holds a complete
summary of the same resolved config is not run again: its result is read back.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from missions.config import MissionConfig
from missions.experiments.executors import Pool, worker_stop
from missions.experiments.tables import row_from_summary, write_tables
from missions.experiments.tasks import Task, condition_order
from missions.signals import StopSignals
from missions.sim import run_sim

__all__ = ["Progress", "RunResult", "finished_row", "run_tasks"]

# The tables are rewritten at most once a second (after every one of a thousand fast
# runs, that would cost more than the runs), and at most for 1/_TABLES_SHARE of the
# time: Table II's thousand rows take 40 ms to write, a share of a core that the
# sweep's workers would otherwise lose.
_TABLES_EVERY_S = 1.0
_TABLES_SHARE = 50


@dataclass(frozen=True)
class RunResult:
    """A finished run, as the progress callback hears of it."""

    task: Task
    row: dict[str, Any]
    resumed: bool


Progress = Callable[[RunResult, int, int], None]
"""``progress(result, done, total)`` after every run (resumed ones first)."""


def _run_one(config: MissionConfig, run_dir: str, plots: bool) -> dict[str, Any]:
    """One run in a worker; its metrics (the folder holds the rest)."""
    # Each step's maps only with --plots: an averaging rule's 300-round team run
    # records 36 MB of them, and a sweep has hundreds of runs.
    summary = run_sim(
        config, Path(run_dir), overwrite=True, plots=plots, record_beliefs=plots, stop=worker_stop()
    )
    return row_from_summary(summary)


def finished_row(task: Task, out: Path) -> dict[str, Any] | None:
    """The result of ``task`` if its folder holds a complete run of the same config."""
    run_dir = out / task.run_dir
    try:
        summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
        resolved = (run_dir / "config.resolved.toml").read_text(encoding="utf-8")
    except (OSError, ValueError):
        return None
    if summary.get("interrupted", True) or not resolved.endswith(task.resolved_toml):
        return None
    return row_from_summary(summary)


def _stream(
    pool: Pool, tasks: Sequence[Task], out: Path, plots: bool, stop: StopSignals | None
) -> Iterator[tuple[Task, dict[str, Any]]]:
    queue = list(reversed(tasks))
    in_flight: dict[Future[dict[str, Any]], Task] = {}
    while queue or in_flight:
        while queue and len(in_flight) < pool.workers:
            task = queue.pop()
            run_dir = str(out / task.run_dir)
            in_flight[pool.executor.submit(_run_one, task.config, run_dir, plots)] = task
        done, _ = wait(in_flight, timeout=0.25, return_when=FIRST_COMPLETED)
        for fut in done:
            yield in_flight.pop(fut), fut.result()
        if stop is not None:
            stop.check()


class _Tables:
    """The rows of each experiment, and its tables rewritten at most once a second (and
    for at most 1/_TABLES_SHARE of the time)."""

    def __init__(self, out: Path, tasks: Sequence[Task]) -> None:
        self.out = out
        self.order = condition_order(tasks)
        self.rows: dict[str, list[dict[str, Any]]] = {e: [] for e in self.order}
        self._dirty: set[str] = set()
        self._written = 0.0
        self._every_s = _TABLES_EVERY_S

    def add(self, task: Task, row: dict[str, Any]) -> dict[str, Any]:
        full = {
            "condition": task.condition,
            "seed": task.seed,
            "run_dir": str(self.out / task.run_dir),
            **row,
        }
        self.rows[task.experiment].append(full)
        self._dirty.add(task.experiment)
        if time.monotonic() - self._written >= self._every_s:
            self.flush()
        return full

    def flush(self) -> None:
        started = time.monotonic()
        for exp in sorted(self._dirty):
            folder = self.out / exp
            folder.mkdir(parents=True, exist_ok=True)
            write_tables(folder, self.rows[exp], self.order[exp])
        self._dirty.clear()
        self._written = time.monotonic()
        self._every_s = max(_TABLES_EVERY_S, _TABLES_SHARE * (self._written - started))


def run_tasks(
    pool: Pool,
    tasks: Sequence[Task],
    out: Path,
    *,
    resume: bool = False,
    plots: bool = False,
    progress: Progress | None = None,
    stop: StopSignals | None = None,
) -> dict[str, list[dict[str, Any]]]:
    """Run ``tasks`` (skipping finished ones with ``resume``); returns each experiment's
    rows. The tables are written as runs finish and once more at the end, also when a
    stop (KeyboardInterrupt) or a failed run ends the sweep."""
    tables = _Tables(out, tasks)
    todo: list[Task] = []
    done = 0
    for task in tasks:
        row = finished_row(task, out) if resume else None
        if row is None:
            todo.append(task)
            continue
        full = tables.add(task, row)
        done += 1
        if progress is not None:
            progress(RunResult(task, full, resumed=True), done, len(tasks))
    try:
        for task, row in _stream(pool, todo, out, plots, stop):
            full = tables.add(task, row)
            done += 1
            if progress is not None:
                progress(RunResult(task, full, resumed=False), done, len(tasks))
    except BaseException:
        pool.interrupt()  # the runs in flight stop after their step in progress
        raise
    finally:
        tables.flush()
    return tables.rows
