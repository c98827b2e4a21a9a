"""An experiment's per-step curves and tracks, read back from its run folders."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from missions.experiments.tasks import Task

__all__ = ["CURVE_METRICS", "load_curves", "load_tracks"]

CURVE_METRICS = ("entropy", "mse", "coverage", "altitude_m", "misalignment")
"""Columns of ``metrics.csv`` the report plots (a team's row, or the one UAV's)."""


def _rows_of(lines: Sequence[str], uav_column: int, uav: str) -> list[list[str]]:
    """The rows of one UAV (``"-1"``: the team's), picked before they are parsed: an
    ``all`` report reads 1.8 million rows and keeps a fifth (a DictReader took 4 s)."""

    def is_theirs(line: str) -> bool:
        fields = line.split(",", uav_column + 1)
        return len(fields) > uav_column and fields[uav_column] == uav

    return list(csv.reader(filter(is_theirs, lines)))


def _run_curves(metrics_csv: Path) -> dict[str, np.ndarray] | None:
    """One run's curves, shape (steps + 1,) each; None when it has no file."""
    try:
        with open(metrics_csv, newline="", encoding="utf-8") as fh:
            header, *lines = fh.read().splitlines()
    except (OSError, ValueError):  # no file, or not even a header
        return None
    columns = next(csv.reader([header]))
    if "uav" not in columns:
        return None
    uav = columns.index("uav")
    rows = _rows_of(lines, uav, "-1") or _rows_of(lines, uav, "0")
    at = {m: columns.index(m) for m in CURVE_METRICS if m in columns}
    return {
        m: np.array(
            [float(r[at[m]]) if m in at and len(r) > at[m] and r[at[m]] else np.nan for r in rows]
        )
        for m in CURVE_METRICS
    }


def load_curves(out: Path, tasks: Sequence[Task]) -> dict[str, dict[str, np.ndarray]]:
    """Per condition and metric, the curves of its runs: shape (runs, steps + 1), the
    runs cut to the shortest (an interrupted run ends early)."""
    per: dict[str, list[dict[str, np.ndarray]]] = {}
    for task in tasks:
        curves = _run_curves(out / task.run_dir / "metrics.csv")
        if curves is not None and curves["entropy"].size:
            per.setdefault(task.condition, []).append(curves)
    result = {}
    for label, runs in per.items():
        n = min(r["entropy"].size for r in runs)
        result[label] = {m: np.stack([r[m][:n] for r in runs]) for m in CURVE_METRICS}
    return result


def load_tracks(run_dir: Path) -> list[np.ndarray]:
    """Each UAV's photo positions, shape (steps + 1, 3): north, east, altitude (m)."""
    with open(run_dir / "trajectory.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    uavs = sorted({int(r["uav"]) for r in rows})
    return [
        np.array(
            [
                [float(r["north_m"]), float(r["east_m"]), float(r["altitude_m"])]
                for r in rows
                if int(r["uav"]) == u
            ]
        )
        for u in uavs
    ]
