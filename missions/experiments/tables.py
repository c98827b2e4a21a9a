"""The tables of an experiment folder: ``runs.csv`` (one row per run) and
``table.csv`` / ``table.md`` (mean and sample standard deviation over seeds per
condition), rewritten whole as runs finish (docs/run-folder.md §11)."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from missions import atomic

__all__ = ["METRICS", "aggregate", "row_from_summary", "write_tables"]

METRICS = (
    "entropy",
    "mse",
    "coverage",
    "final_altitude_m",
    "mean_altitude_m",
    "misalignment",
    "exchanges",
    "ms_per_step",
)
"""Per run; ``misalignment`` and ``exchanges`` are NaN for one UAV."""


def row_from_summary(summary: dict[str, Any]) -> dict[str, Any]:
    """A run's metrics from its ``summary.json``."""
    f = summary["final"]
    nan = float("nan")
    return {
        "entropy": f["entropy"],
        "mse": f["mse"],
        "coverage": f["coverage"],
        "final_altitude_m": f["altitude_m"],
        "mean_altitude_m": summary["mean_altitude_m"],
        "misalignment": f.get("misalignment", nan),
        "exchanges": summary.get("exchanges", nan) if summary.get("uavs", 1) > 1 else nan,
        "ms_per_step": summary["ms_per_step"],
        "steps": summary["steps"],
    }


def aggregate(rows: Sequence[dict[str, Any]], order: Sequence[str]) -> list[dict[str, Any]]:
    """Mean and sample std (ddof 1; 0 for one seed) per condition, in ``order``."""
    by_condition: dict[str, list[dict[str, Any]]] = {}
    # By seed: a mean does not depend on the order the runs finished in (a float sum
    # does), so every executor writes the same tables.
    for r in sorted(rows, key=lambda r: r["seed"]):
        by_condition.setdefault(r["condition"], []).append(r)
    table = []
    for label in order:
        mine = by_condition.get(label)
        if not mine:
            continue
        entry: dict[str, Any] = {"condition": label, "runs": len(mine)}
        for m in METRICS:
            vals = np.array([r[m] for r in mine], dtype=float)
            if np.isnan(vals).all():
                entry[m] = entry[m + "_std"] = math.nan
                continue
            entry[m] = float(np.nanmean(vals))
            entry[m + "_std"] = float(np.nanstd(vals, ddof=1)) if vals.size > 1 else 0.0
        table.append(entry)
    return table


def _cell(value: Any) -> Any:
    return "" if isinstance(value, float) and math.isnan(value) else value


def _write_csv(path: Path, cols: list[str], rows: Sequence[dict[str, Any]]) -> None:
    with atomic.replacing(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, cols, extrasaction="ignore")
        w.writeheader()
        w.writerows({k: _cell(v) for k, v in r.items()} for r in rows)


def _markdown(table: Sequence[dict[str, Any]]) -> str:
    team = any(not math.isnan(e["misalignment"]) for e in table)
    head = "| condition | runs | entropy | MSE | coverage | final alt. (m) | mean alt. (m) |"
    rule = "|---|---|---|---|---|---|---|"
    if team:
        head += " misalignment | exchanges |"
        rule += "---|---|"
    lines = [head, rule]
    for e in table:
        line = (
            f"| {e['condition']} | {e['runs']} | {e['entropy']:.0f} ± {e['entropy_std']:.0f} "
            f"| {e['mse']:.4f} ± {e['mse_std']:.4f} | {e['coverage']:.3f} ± "
            f"{e['coverage_std']:.3f} | {e['final_altitude_m']:.2f} | "
            f"{e['mean_altitude_m']:.2f} ± {e['mean_altitude_m_std']:.2f} |"
        )
        if team:
            line += f" {e['misalignment']:.4f} ± {e['misalignment_std']:.4f} |"
            line += f" {e['exchanges']:.0f} |"
        lines.append(line)
    return "\n".join(lines) + "\n"


def write_tables(out: Path, rows: Sequence[dict[str, Any]], order: Sequence[str]) -> None:
    """``runs.csv`` sorted by condition (in ``order``) and seed, then ``table.csv`` and
    ``table.md`` over the finished runs."""
    rank = {label: i for i, label in enumerate(order)}
    run_cols = ["condition", "seed", *METRICS, "steps", "run_dir"]
    _write_csv(
        out / "runs.csv",
        run_cols,
        sorted(rows, key=lambda r: (rank.get(r["condition"], len(rank)), r["seed"])),
    )
    table = aggregate(rows, order)
    if not table:
        return
    _write_csv(out / "table.csv", list(table[0]), table)
    atomic.write_text(out / "table.md", _markdown(table))
