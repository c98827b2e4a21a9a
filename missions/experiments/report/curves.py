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


def _run_curves(metrics_csv: Path) -> dict[str, np.ndarray] | None:
    """One run's curves, shape (steps + 1,) each; None when it has no file."""
    try:
        with open(metrics_csv, newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except OSError:
        return None
    team = [r for r in rows if r["uav"] == "-1"]
    rows = team or [r for r in rows if r["uav"] == "0"]
    return {m: np.array([float(r[m]) if r.get(m) else np.nan for r in rows]) for m in CURVE_METRICS}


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
