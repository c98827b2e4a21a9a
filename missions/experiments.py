"""Experiment sweeps: one mission file, conditions × seeds, on local processes.

``uavsense experiment CONFIG --vary planner.kind=ig,sweep,random --seeds 5`` runs every
combination of the varied keys for seeds ``seed0 … seed0 + n − 1``, each into its own
run folder ``OUT/<condition>/seed<k>``, and keeps two tables up to date as runs finish:
``runs.csv`` (one row per run) and ``table.csv`` / ``table.md`` (mean and standard
deviation over seeds per condition). A crash or Ctrl-C keeps the finished runs.
"""

from __future__ import annotations

import csv
import itertools
import json
import multiprocessing
import os
import signal
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from missions import atomic
from missions.config import MissionError, Override, format_override, load_mission
from missions.run_folder import prepare_out_dir
from missions.signals import StopSignals
from missions.sim import run_sim

__all__ = ["Condition", "conditions_from_vary", "run_experiment"]

METRICS = ("entropy", "mse", "coverage", "final_altitude_m", "mean_altitude_m", "ms_per_step")


@dataclass(frozen=True)
class Condition:
    """One combination of varied keys, e.g. ``(("planner.kind", "ig"),)``."""

    settings: tuple[tuple[str, str], ...]

    @property
    def label(self) -> str:
        if not self.settings:
            return "base"
        return "_".join(f"{k.split('.')[-1]}-{v}" for k, v in self.settings)

    @property
    def overrides(self) -> list[str]:
        return [f"{k}={v}" for k, v in self.settings]


def conditions_from_vary(vary: Sequence[str]) -> list[Condition]:
    """``["planner.kind=ig,sweep", "sensor.fov_deg=30,46"]`` → their cartesian product."""
    axes = []
    for item in vary:
        key, sep, values = item.partition("=")
        vals = [v.strip() for v in values.split(",") if v.strip()]
        if not sep or "." not in key or not vals:
            raise MissionError(
                f"--vary {item!r}: expected section.key=v1,v2,... "
                "e.g. --vary planner.kind=ig,sweep,random"
            )
        axes.append([(key.strip(), v) for v in vals])
    return [Condition(tuple(combo)) for combo in itertools.product(*axes)]


def _run_one(
    config: str, overrides: list[Override | str], out_dir: str, plots: bool
) -> dict[str, Any]:
    cfg = load_mission(config, overrides)
    summary = run_sim(cfg, Path(out_dir), plots=plots)
    f = summary["final"]
    return {
        "entropy": f["entropy"],
        "mse": f["mse"],
        "coverage": f["coverage"],
        "final_altitude_m": f["altitude_m"],
        "mean_altitude_m": summary["mean_altitude_m"],
        "ms_per_step": summary["ms_per_step"],
        "steps": summary["steps"],
    }


def _aggregate(rows: list[dict[str, Any]], conditions: list[Condition]) -> list[dict[str, Any]]:
    table = []
    for cond in conditions:
        mine = [r for r in rows if r["condition"] == cond.label]
        if not mine:
            continue
        entry: dict[str, Any] = {"condition": cond.label, "runs": len(mine)}
        for m in METRICS:
            vals = np.array([r[m] for r in mine], dtype=float)
            entry[m] = float(vals.mean())
            entry[m + "_std"] = float(vals.std(ddof=1)) if vals.size > 1 else 0.0
        table.append(entry)
    return table


def _write_tables(out: Path, rows: list[dict[str, Any]], table: list[dict[str, Any]]) -> None:
    run_cols = ["condition", "seed", *METRICS, "steps", "run_dir"]
    with (
        atomic.replacing(out / "runs.csv") as tmp,
        open(tmp, "w", newline="", encoding="utf-8") as fh,
    ):
        w = csv.DictWriter(fh, run_cols)
        w.writeheader()
        w.writerows(sorted(rows, key=lambda r: (r["condition"], r["seed"])))
    if not table:
        return
    cols = list(table[0])
    with (
        atomic.replacing(out / "table.csv") as tmp,
        open(tmp, "w", newline="", encoding="utf-8") as fh,
    ):
        w = csv.DictWriter(fh, cols)
        w.writeheader()
        w.writerows(table)
    lines = [
        "| condition | runs | entropy | MSE | coverage | final alt. (m) | mean alt. (m) |",
        "|---|---|---|---|---|---|---|",
    ]
    for e in table:
        lines.append(
            f"| {e['condition']} | {e['runs']} | {e['entropy']:.0f} ± {e['entropy_std']:.0f} "
            f"| {e['mse']:.4f} ± {e['mse_std']:.4f} | {e['coverage']:.3f} ± "
            f"{e['coverage_std']:.3f} | {e['final_altitude_m']:.2f} | "
            f"{e['mean_altitude_m']:.2f} ± {e['mean_altitude_m_std']:.2f} |"
        )
    atomic.write_text(out / "table.md", "\n".join(lines) + "\n")


def _worker_signals() -> None:
    """A worker runs with Python's own signal handling, not the parent's stop
    request: Ctrl-C interrupts its run, which still writes its summary."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _interrupt_workers() -> None:
    for worker in multiprocessing.active_children():
        if worker.pid is not None:
            os.kill(worker.pid, signal.SIGINT)


_Task = tuple["Condition", int, list[Override | str], Path]


def _results(
    pool: Executor,
    tasks: Sequence[_Task],
    config: str,
    plots: bool,
    workers: int,
    stop: StopSignals | None,
) -> Iterator[tuple[_Task, dict[str, Any]]]:
    """Each task with its result, as runs finish. At most ``workers`` runs are handed
    to the pool at a time, so that a stop leaves no run queued behind the ones in
    flight; raises KeyboardInterrupt once ``stop`` is requested."""
    queue = list(tasks)
    in_flight: dict[Future[dict[str, Any]], _Task] = {}
    while queue or in_flight:
        while queue and len(in_flight) < workers:
            task = queue.pop(0)
            _, _, overrides, run_dir = task
            in_flight[pool.submit(_run_one, config, overrides, str(run_dir), plots)] = task
        done, _ = wait(in_flight, timeout=0.25, return_when=FIRST_COMPLETED)
        for fut in done:
            yield in_flight.pop(fut), fut.result()
        if stop is not None:
            stop.check()


def run_experiment(
    config: str | Path,
    out: Path,
    *,
    vary: Sequence[str] = (),
    seeds: int = 5,
    base_overrides: Sequence[Override | str] = (),
    jobs: int | None = None,
    plots: bool = False,
    overwrite: bool = False,
    executor: Executor | None = None,
    on_result: Callable[[dict[str, Any], int, int], None] | None = None,
    stop: StopSignals | None = None,
) -> list[dict[str, Any]]:
    """Run every condition × seed; returns the per-condition table (mean and std).

    Every condition is validated before any run starts, so a bad ``--vary`` value
    fails at once with the key it names. A stop requested through ``stop`` ends the
    sweep (KeyboardInterrupt) with the finished runs in the tables.
    """
    if seeds < 1:
        raise MissionError(f"--seeds {seeds}: must be at least 1")
    conditions = conditions_from_vary(vary)
    seed0 = load_mission(config, list(base_overrides)).mission.seed
    for cond in conditions:
        load_mission(config, [*base_overrides, *cond.overrides])
    prepare_out_dir(out, overwrite=overwrite)
    atomic.write_text(
        out / "experiment.json",
        json.dumps(
            {
                "config": str(Path(config).resolve()),
                "vary": list(vary),
                "seeds": seeds,
                "seed0": seed0,
                "overrides": [format_override(o) for o in base_overrides],
                "conditions": [c.label for c in conditions],
            },
            indent=2,
        )
        + "\n",
    )
    tasks: list[_Task] = [
        (
            cond,
            seed0 + k,
            [*base_overrides, *cond.overrides, f"mission.seed={seed0 + k}"],
            out / cond.label / f"seed{seed0 + k}",
        )
        for cond in conditions
        for k in range(seeds)
    ]
    own = executor is None
    workers = jobs or max(1, (os.cpu_count() or 1))
    pool = executor or ProcessPoolExecutor(max_workers=workers, initializer=_worker_signals)
    rows: list[dict[str, Any]] = []
    try:
        for (cond, seed, _, run_dir), result in _results(
            pool, tasks, str(config), plots, workers, stop
        ):
            row = {"condition": cond.label, "seed": seed, "run_dir": str(run_dir), **result}
            rows.append(row)
            _write_tables(out, rows, _aggregate(rows, conditions))
            if on_result is not None:
                on_result(row, len(rows), len(tasks))
    except KeyboardInterrupt:
        if own:
            _interrupt_workers()  # their runs stop after the step in progress
        raise
    finally:
        if own:
            pool.shutdown(wait=True, cancel_futures=True)
    return _aggregate(rows, conditions)
