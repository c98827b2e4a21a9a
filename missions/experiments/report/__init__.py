"""``REPORT.md`` of an experiment folder: ours beside the paper, with the figures.

For each experiment (each one ``all`` includes): the paper's values beside ours (mean
± sd over seeds, the ratio), a sentence for every value more than a factor of 2 from
the paper's and for every ordering the paper states that ours does not hold, and the
figures (PNG embedded, PDF beside) — the curves with spread bands, the 3-D
trajectories, the fusion panels. Written from the run folders, so it can be rewritten
at any time (``missions.experiments.report.write_report``).
"""

from __future__ import annotations

import platform
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from missions import atomic
from missions.experiments.report import sections
from missions.experiments.report.figures import Painter
from missions.experiments.spec import ExperimentSpec
from missions.experiments.tables import aggregate
from missions.experiments.tasks import Task

__all__ = ["write_report"]


def _rows(out: Path, tasks: Sequence[Task]) -> list[dict[str, Any]]:
    from missions.experiments.runner import finished_row

    rows = []
    for task in tasks:
        row = finished_row(task, out)
        if row is not None:
            rows.append({"condition": task.condition, "seed": task.seed, **row})
    return rows


def _leaf(
    leaf: ExperimentSpec,
    tasks: Sequence[Task],
    out: Path,
    base: Path,
    figures: Path,
    painter: Painter,
) -> list[str]:
    """The section of one experiment."""
    rows = _rows(out, tasks)
    table = aggregate(rows, list(dict.fromkeys(t.condition for t in tasks)))
    lines = [f'<a id="{leaf.name}"></a>', f"## {leaf.title}", ""]
    if leaf.notes:
        lines += [" ".join(leaf.notes.split()), ""]
    if leaf.report == "sensing":
        return lines + sections.sensing(leaf, figures, out, painter=painter)
    if not table:
        return [*lines, "No finished runs yet.", ""]
    seeds = sorted({r["seed"] for r in rows})
    lines += [
        f"{len(rows)} runs: {len(table)} conditions × seeds {seeds[0]}…{seeds[-1]}; "
        f"tables in `{(base / 'table.md').relative_to(out)}`.",
        "",
    ]
    lines += sections.comparison(leaf, table)
    curves = sections.load_curves(out, tasks)
    if leaf.report == "fusion":
        lines += sections.fusion(leaf, table, curves, tasks, figures, out, painter=painter)
    else:
        lines += sections.curves(leaf, table, curves, figures, out, painter=painter)
    return lines + sections.trajectories(leaf, tasks, figures, out, painter=painter)


def write_report(
    spec: ExperimentSpec,
    out: Path,
    tasks: Sequence[Task],
    *,
    command: str = "",
    facts: Sequence[str] = (),
    workers: int = 1,
) -> Path:
    """Write ``out/REPORT.md`` (and its figures under ``out/figures``); returns its path.

    ``command`` is the command that rewrites it (shown), ``facts`` lines shown under
    the title (how long the runs took, on what); ``workers`` figures are drawn at once
    (in processes of their own when more than one). Only finished runs count; an
    experiment with none yet says so. REPORT.md is written once every figure is."""
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    leaves = spec.leaves()
    lines = [
        f"# {spec.title}",
        "",
        f"Written {time.strftime('%Y-%m-%d %H:%M')} from the run folders below this file "
        f"(Python {platform.python_version()}, numpy {np.__version__}). "
        "Ours: mean ± sample sd over seeds; ratio: ours / the paper's.",
        "",
    ]
    if command:
        lines += [f"Rewrite it (runs nothing that is done): `{command} --resume`", ""]
    lines += [f"- {fact}" for fact in facts]
    if facts:
        lines.append("")
    if len(leaves) > 1:
        lines += ["Contents: " + " · ".join(f"[{leaf.title}](#{leaf.name})" for leaf in leaves)]
        lines.append("")
    with Painter(workers) as painter:
        for leaf in leaves:
            name = leaf.name if spec.include else ""
            mine = [t for t in tasks if t.experiment == name]
            lines += _leaf(leaf, mine, out, out / name, figures, painter)
    path = out / "REPORT.md"
    atomic.write_text(path, "\n".join(lines).rstrip() + "\n")
    return path
