"""The parts of REPORT.md: Markdown lines, and the figures they embed."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from missions.experiments.report import compare, figures
from missions.experiments.report.curves import load_curves, load_tracks
from missions.experiments.report.sensing import sensing_curves
from missions.experiments.spec import ExperimentSpec
from missions.experiments.tasks import Task

__all__ = ["comparison", "curves", "fmt", "fusion", "load_curves", "sensing", "trajectory"]

_NAMES = {
    "entropy": "entropy",
    "mse": "MSE",
    "coverage": "coverage",
    "final_altitude_m": "final alt. (m)",
    "mean_altitude_m": "mean alt. (m)",
    "misalignment": "misalignment",
    "exchanges": "exchanges",
}
_PANELS = ("entropy", "mse", "altitude_m", "coverage")


def fmt(value: float, sd: float | None = None) -> str:
    """A number as the report shows it (4 significant digits), with its sd."""
    if math.isnan(value):
        return "—"
    text = f"{value:.4g}" if abs(value) < 1e4 else f"{value:.0f}"
    if sd is None or math.isnan(sd):
        return text
    return text + (f" ± {sd:.2g}" if abs(sd) < 1e4 else f" ± {sd:.0f}")


def _image(path: Path, out: Path, caption: str) -> list[str]:
    return [f"![{caption}]({path.relative_to(out).as_posix()})", ""]


def comparison(spec: ExperimentSpec, table: Sequence[dict[str, Any]]) -> list[str]:
    """Ours beside the paper for every condition the paper gives a value for (all
    conditions when it gives none), then the disagreements and orderings."""
    metrics = [m for m in spec.metrics if m in _NAMES]
    with_paper = [
        e for e in table if any(compare.paper_value(spec, e["condition"], m) for m in metrics)
    ]
    shown = with_paper or list(table)
    head = "| condition | runs | " + " | ".join(
        f"{_NAMES[m]}: ours | paper | ratio" if with_paper else _NAMES[m] for m in metrics
    )
    cols = 2 + len(metrics) * (3 if with_paper else 1)
    lines = [head + " |", "|" + "---|" * cols]
    for e in shown:
        cells = [e["condition"], str(e["runs"])]
        for m in metrics:
            ours = fmt(e.get(m, math.nan), e.get(m + "_std"))
            if not with_paper:
                cells.append(ours)
                continue
            paper = compare.paper_value(spec, e["condition"], m)
            ratio = e.get(m, math.nan) / paper if paper else math.nan
            shown_ratio = "—" if math.isnan(ratio) else f"{ratio:.2f}"
            cells += [ours, "—" if paper is None else fmt(paper), shown_ratio]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    off = compare.disagreements(spec, table)
    lines += [f"**More than ×{compare.FACTOR:g} from the paper** ({len(off)}):", ""]
    lines += [f"- {d.sentence()}" for d in off] or ["- none"]
    lines.append("")
    checks = compare.check_claims(spec, table)
    if checks:
        lines += ["**The paper's orderings:**", ""]
        lines += [f"- {c.sentence()}" for c in checks]
        lines.append("")
    return lines


def _grid_of(label: str) -> str:
    return label.split("/", 1)[0]


def curves(
    spec: ExperimentSpec,
    table: Sequence[dict[str, Any]],
    runs: dict[str, dict[str, np.ndarray]],
    folder: Path,
    out: Path,
) -> list[str]:
    """One figure per grid (or one for all, when each grid is one condition): the four
    metric curves, a band per condition."""
    grids = list(dict.fromkeys(_grid_of(e["condition"]) for e in table))
    one_each = all("/" not in e["condition"] for e in table)
    groups = [("", [e["condition"] for e in table])] if one_each else [
        (g, [e["condition"] for e in table if _grid_of(e["condition"]) == g]) for g in grids
    ]  # fmt: skip
    lines = []
    for grid, labels in groups:
        panels = [(m, m, {lab: runs[lab][m] for lab in labels if lab in runs}) for m in _PANELS]
        path = folder / f"{spec.name}{'-' + grid if grid else ''}-curves.png"
        figures.plot_band_panels(path, panels, title=f"{spec.title} {grid}".strip())
        lines += _image(path, out, f"{spec.name} {grid} curves")
    return lines


def _team_keys(tasks: Sequence[Task]) -> dict[str, tuple[str, str, str, str]]:
    """Per condition: planner, sharing, range (with its unit) and fusion rule."""
    keys = {}
    for t in tasks:
        team = t.config.team
        rng = (
            f"R={team.comm_range_steps:g} steps"
            if team.comm_metric == "lattice-box"
            else f"R={team.comm_range_m:g} m"
        )
        keys[t.condition] = (t.config.planner.kind, team.sharing, rng, team.fusion)
    return keys


def _fusion_table(
    spec: ExperimentSpec,
    table: Sequence[dict[str, Any]],
    keys: dict[str, tuple[str, str, str, str]],
    grid: str,
    metric: str,
) -> list[str]:
    """The paper's Table II layout for one grid (one meaning of R): planner × rule
    rows, sharing × range columns, each cell ``ours (paper)``."""
    by = {keys[e["condition"]]: e for e in table if _grid_of(e["condition"]) == grid}
    if not by:
        return []
    planners = list(dict.fromkeys(k[0] for k in by))
    rules = list(dict.fromkeys(k[3] for k in by))
    columns = list(dict.fromkeys((k[1], k[2]) for k in by))
    head = "| planner | rule | " + " | ".join(f"{s.upper()} {r}" for s, r in columns) + " |"
    lines = [head, "|" + "---|" * (2 + len(columns))]
    for planner in planners:
        for rule in rules:
            cells = [planner, rule]
            for sharing, rng in columns:
                e = by.get((planner, sharing, rng, rule))
                if e is None:
                    cells.append("")
                    continue
                paper = compare.paper_value(spec, e["condition"], metric)
                ours = fmt(e[metric], e[metric + "_std"])
                cells.append(ours if paper is None else f"{ours} ({fmt(paper)})")
            lines.append("| " + " | ".join(cells) + " |")
    return [*lines, ""]


def fusion(
    spec: ExperimentSpec,
    table: Sequence[dict[str, Any]],
    runs: dict[str, dict[str, np.ndarray]],
    tasks: Sequence[Task],
    folder: Path,
    out: Path,
) -> list[str]:
    """Table II in the paper's layout per grid (meaning of R), and the panels of
    Figs. 5–7: per grid, sharing and range, MSE, misalignment and altitude per rule,
    a row of panels per planner; the grids that share nothing in one figure."""
    keys = _team_keys(tasks)
    lines = []
    grids = list(dict.fromkeys(_grid_of(e["condition"]) for e in table))
    shared = [g for g in grids if any(keys[e["condition"]][1] != "none" for e in table
                                       if _grid_of(e["condition"]) == g)]  # fmt: skip
    for grid in shared:
        for metric in ("mse", "misalignment"):
            rows = _fusion_table(spec, table, keys, grid, metric)
            if rows:
                lines += [f"**{_NAMES[metric]}, grid `{grid}`**, ours (paper):", "", *rows]
    labels = [e["condition"] for e in table if e["condition"] in runs]
    metrics = ("mse", "misalignment", "altitude_m")
    alone = [lab for lab in labels if _grid_of(lab) not in shared]
    if alone:
        panels = [(m, m, {lab: runs[lab][m] for lab in alone}) for m in metrics]
        path = folder / f"{spec.name}-unshared.png"
        figures.plot_band_panels(path, panels, columns=3, title="no sharing")
        lines += _image(path, out, "no sharing")
    for grid in shared:
        mine = [lab for lab in labels if _grid_of(lab) == grid]
        for sharing, rng in dict.fromkeys(keys[lab][1:3] for lab in mine):
            panels = []
            for planner in dict.fromkeys(keys[lab][0] for lab in mine):
                chosen = [lab for lab in mine if keys[lab][:3] == (planner, sharing, rng)]
                for m in metrics:
                    band = {keys[lab][3]: runs[lab][m] for lab in chosen}
                    panels.append((f"{planner}, {sharing.upper()}, {rng}", m, band))
            tag = f"{grid}-{sharing}-{rng.replace('=', '').replace(' ', '')}"
            path = folder / f"{spec.name}-{tag}.png"
            figures.plot_band_panels(path, panels, columns=3, title=f"{grid}: {sharing} {rng}")
            lines += _image(path, out, tag)
    return lines


def trajectory(spec: ExperimentSpec, task: Task, folder: Path, out: Path) -> list[str]:
    """The 3-D photo positions of one run (the experiment's first)."""
    from missions import report

    tracks = load_tracks(out / task.run_dir)
    path = folder / f"{spec.name}-trajectory3d.png"
    labels = [f"UAV {i}" for i in range(len(tracks))]
    report.plot_trajectory3d(path, tracks, labels, task.config.field.size_m)
    caption = f"{task.condition}, seed {task.seed}: 3-D trajectory"
    return [*_image(path, out, caption), f"3-D trajectory: {task.condition}, seed {task.seed}.", ""]


def sensing(spec: ExperimentSpec, folder: Path, out: Path) -> list[str]:
    """Fig. 1 and a table of the best altitude per configuration."""
    c = sensing_curves(dict(spec.sensing))
    path = folder / f"{spec.name}-sensing.png"
    figures.plot_sensing(path, c.altitude_m, c.error_rates, c.gains, c.best_altitude_m)
    lines = _image(path, out, "sensing curves")
    lines += ["| configuration | best altitude (m) |", "|---|---|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in c.best_altitude_m.items()]
    return [*lines, ""]
