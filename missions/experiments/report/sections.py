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

__all__ = ["comparison", "curves", "fmt", "fusion", "load_curves", "sensing", "trajectories"]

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
_TEAM_PANELS = ("mse", "misalignment", "altitude_m")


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


def _cells(spec: ExperimentSpec, e: dict[str, Any], m: str, papered: bool) -> list[str]:
    """A condition's cells for metric ``m``: ours, and (``papered``) the paper's and the
    ratio."""
    ours = fmt(e.get(m, math.nan), e.get(m + "_std"))
    if not papered:
        return [ours]
    paper = compare.paper_value(spec, e["condition"], m)
    ratio = e.get(m, math.nan) / paper if paper else math.nan
    return [
        ours,
        "—" if paper is None else fmt(paper),
        "—" if math.isnan(ratio) else f"{ratio:.2f}",
    ]


def comparison(spec: ExperimentSpec, table: Sequence[dict[str, Any]]) -> list[str]:
    """Ours beside the paper for every condition the paper gives a value for (all
    conditions when it gives none), then the disagreements and orderings."""
    metrics = [m for m in spec.metrics if m in _NAMES]
    papered = {
        m: any(compare.paper_value(spec, e["condition"], m) is not None for e in table)
        for m in metrics
    }
    with_paper = [
        e
        for e in table
        if any(compare.paper_value(spec, e["condition"], m) is not None for m in metrics)
    ]
    shown = with_paper or list(table)
    head = "| condition | runs | " + " | ".join(
        f"{_NAMES[m]}: ours | paper | ratio" if papered[m] else _NAMES[m] for m in metrics
    )
    cols = 2 + sum(3 if papered[m] else 1 for m in metrics)
    lines = [head + " |", "|" + "---|" * cols]
    for e in shown:
        cells = [e["condition"], str(e["runs"])]
        for m in metrics:
            cells += _cells(spec, e, m, papered[m])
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
    *,
    painter: figures.Painter,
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
        painter.draw(figures.plot_band_panels, path, panels, title=f"{spec.title} {grid}".strip())
        lines += _image(path, out, f"{spec.name} {grid} curves")
    return lines


_Keys = dict[str, tuple[str, str, str, str, str]]


def _team_keys(tasks: Sequence[Task]) -> _Keys:
    """Per condition: planner, sharing, range (with its unit), fusion rule, schedule."""
    keys = {}
    for t in tasks:
        team = t.config.team
        rng = (
            f"R={team.comm_range_steps:g} steps"
            if team.comm_metric == "lattice-box"
            else f"R={team.comm_range_m:g} m"
        )
        keys[t.condition] = (t.config.planner.kind, team.sharing, rng, team.fusion, team.schedule)
    return keys


def _fusion_table(
    spec: ExperimentSpec, table: Sequence[dict[str, Any]], keys: _Keys, grid: str, metric: str
) -> list[str]:
    """The paper's Table II layout for one grid (one meaning of R): planner × rule
    rows, sharing × range columns, each cell ``ours (paper)``."""
    by = {keys[e["condition"]][:4]: e for e in table if _grid_of(e["condition"]) == grid}
    planners = list(dict.fromkeys(k[0] for k in by))
    rules = list(dict.fromkeys(k[3] for k in by))
    # The paper's column order: range, then sharing (BS R=5, BM R=5, BS R=25, …).
    columns = sorted(
        dict.fromkeys((k[1], k[2]) for k in by), key=lambda c: (_range(c[1]), c[0] != "bs")
    )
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


def _range(label: str) -> float:
    """The number of a range label (``"R=25 m"`` → 25)."""
    return float(label.split("=", 1)[1].split()[0])


def _schedule_table(table: Sequence[dict[str, Any]], keys: _Keys, grid: str) -> list[str]:
    """A grid that varies the round schedule: one row per planner and schedule."""
    lines = [
        f"**Round schedules, grid `{grid}`** (sequential: ours; synchronous: the "
        "reference simulator's):",
        "",
        "| planner | sharing, range, rule | schedule | MSE | entropy | misalignment | exchanges |",
        "|---|---|---|---|---|---|---|",
    ]
    for e in table:
        if _grid_of(e["condition"]) != grid:
            continue
        planner, sharing, rng, rule, schedule = keys[e["condition"]]
        lines.append(
            f"| {planner} | {sharing.upper()}, {rng}, {rule} | {schedule} | "
            + " | ".join(fmt(e[m], e[m + "_std"]) for m in ("mse", "entropy", "misalignment"))
            + f" | {fmt(e['exchanges'], e['exchanges_std'])} |"
        )
    return [*lines, ""]


def _rule_panels(
    spec: ExperimentSpec,
    runs: dict[str, dict[str, np.ndarray]],
    keys: _Keys,
    grid: str,
    labels: Sequence[str],
    folder: Path,
    out: Path,
    painter: figures.Painter,
) -> list[str]:
    """Figs. 5–7 for one grid: a figure per sharing and range, a row per planner, a
    line per rule, panels MSE, misalignment and altitude."""
    lines = []
    mine = [lab for lab in labels if _grid_of(lab) == grid]
    for sharing, rng in dict.fromkeys(keys[lab][1:3] for lab in mine):
        panels = []
        for planner in dict.fromkeys(keys[lab][0] for lab in mine):
            chosen = [lab for lab in mine if keys[lab][:3] == (planner, sharing, rng)]
            for m in _TEAM_PANELS:
                band = {keys[lab][3]: runs[lab][m] for lab in chosen}
                panels.append((f"{planner}, {sharing.upper()}, {rng}", m, band))
        tag = f"{grid}-{sharing}-{rng.replace('=', '').replace(' ', '')}"
        path = folder / f"{spec.name}-{tag}.png"
        title = f"{grid}: {sharing} {rng}"
        painter.draw(figures.plot_band_panels, path, panels, columns=3, title=title)
        lines += _image(path, out, tag)
    return lines


def fusion(
    spec: ExperimentSpec,
    table: Sequence[dict[str, Any]],
    runs: dict[str, dict[str, np.ndarray]],
    tasks: Sequence[Task],
    folder: Path,
    out: Path,
    *,
    painter: figures.Painter,
) -> list[str]:
    """Table II in the paper's layout per grid (meaning of R), a table per grid that
    varies the schedule, and the panels of Figs. 5–7; the grids that share nothing in
    one figure."""
    keys = _team_keys(tasks)
    grids: dict[str, set[tuple[str, str]]] = {}
    for e in table:
        k = keys[e["condition"]]
        grids.setdefault(_grid_of(e["condition"]), set()).add((k[1], k[4]))
    unshared = [g for g, kinds in grids.items() if all(s == "none" for s, _ in kinds)]
    schedules = [g for g, kinds in grids.items() if len({sc for _, sc in kinds}) > 1]
    shared = [g for g in grids if g not in unshared and g not in schedules]
    lines = []
    for grid in shared:
        for metric in ("mse", "misalignment"):
            rows = _fusion_table(spec, table, keys, grid, metric)
            lines += [f"**{_NAMES[metric]}, grid `{grid}`**, ours (paper):", "", *rows]
    for grid in schedules:
        lines += _schedule_table(table, keys, grid)
    labels = [e["condition"] for e in table if e["condition"] in runs]
    alone = [lab for lab in labels if _grid_of(lab) in unshared]
    if alone:
        panels = [(m, m, {lab: runs[lab][m] for lab in alone}) for m in _TEAM_PANELS]
        path = folder / f"{spec.name}-unshared.png"
        painter.draw(figures.plot_band_panels, path, panels, columns=3, title="no sharing")
        lines += _image(path, out, "no sharing")
    for grid in shared:
        lines += _rule_panels(spec, runs, keys, grid, labels, folder, out, painter)
    return lines


def trajectories(
    spec: ExperimentSpec,
    tasks: Sequence[Task],
    folder: Path,
    out: Path,
    *,
    painter: figures.Painter,
) -> list[str]:
    """The 3-D photo positions of the first finished run of each grid (IG's, where the
    grid varies the planner: its first condition), in one figure."""
    firsts: dict[str, Task] = {}
    for t in tasks:
        if _grid_of(t.condition) not in firsts and (out / t.run_dir / "trajectory.csv").is_file():
            firsts[_grid_of(t.condition)] = t
    if not firsts:
        return []
    chosen = list(firsts.values())[:4]
    path = folder / f"{spec.name}-trajectories.png"
    painter.draw(
        figures.plot_tracks,
        path,
        [(f"{t.condition}, seed {t.seed}", load_tracks(out / t.run_dir)) for t in chosen],
        chosen[0].config.field.size_m,
    )
    return _image(path, out, "3-D trajectories")


def sensing(
    spec: ExperimentSpec, folder: Path, out: Path, *, painter: figures.Painter
) -> list[str]:
    """Fig. 1 and a table of the best altitude per configuration."""
    c = sensing_curves(dict(spec.sensing))
    path = folder / f"{spec.name}-sensing.png"
    painter.draw(
        figures.plot_sensing, path, c.altitude_m, c.error_rates, c.gains, c.best_altitude_m
    )
    lines = _image(path, out, "sensing curves")
    lines += ["| configuration | best altitude (m) |", "|---|---|"]
    top = float(c.altitude_m[-1])
    lines += [
        f"| {k} | {v:.1f} |"
        if v < top
        else f"| {k} | ≥ {top:.0f} (still rising at the curve's end) |"
        for k, v in c.best_altitude_m.items()
    ]
    return [*lines, ""]
