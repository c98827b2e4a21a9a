"""Experiment files: a grid of mission keys × seeds, and the paper's values, as data.

An experiment is a TOML file (the built-in ones live beside this module, one per
table or figure of the paper)::

    [experiment]
    title = "Table I: IG and the baselines after 300 steps"
    seeds = 10                      # default for --seeds
    report = "table"                # how REPORT.md shows it: table | curves | fusion | sensing

    [[grid]]                        # one or more; their conditions are concatenated
    name = "synthetic-30"
    mission = "../configs/table1-synthetic-30.toml"   # relative to this file
    set = { "mission.steps" = 300 } # fixed overrides (optional)
    vary = { "planner.kind" = ["ig", "random", "sweep"] }   # cartesian product

    [[paper]]                       # the paper's values, for the report (optional)
    condition = "synthetic-30/kind-ig"   # a pattern: "*/kind-ig_*" matches many
    mse = 0.0274

``include = ["table1", "fig4"]`` in ``[experiment]`` makes an experiment of others
(``all``). A condition is named ``<grid>/<varied keys>`` (``kind-ig_fov_deg-30``: the
last part of each key, its value), or ``<grid>`` when the grid varies nothing; its
runs go to ``OUT/<grid>/<varied keys>/seed<k>``, under ``OUT/<experiment>/`` when
included in another.
"""

from __future__ import annotations

import fnmatch
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from missions.config import MissionError, Override

__all__ = [
    "BUILTIN_DIR",
    "REPORT_KINDS",
    "ExperimentSpec",
    "Grid",
    "PaperValue",
    "builtin_names",
    "find_experiment",
    "is_experiment_file",
    "load_experiment",
]

BUILTIN_DIR = Path(__file__).parent
REPORT_KINDS = ("table", "curves", "fusion", "sensing")
_TOP_KEYS = {"experiment", "grid", "paper", "sensing", "why", "claim"}
_EXPERIMENT_KEYS = {"title", "seeds", "report", "include", "metrics", "notes"}
_GRID_KEYS = {"name", "mission", "set", "vary"}


@dataclass(frozen=True)
class Grid:
    """One mission file × the cartesian product of its varied keys.

    Attributes
    ----------
    name : str
        Prefix of its conditions' names.
    mission : Path
        The mission file (absolute).
    fixed : tuple of Override
        Overrides applied to every condition, before the varied ones.
    axes : tuple of (key, values)
        The varied keys in file order; values as the file gives them.
    """

    name: str
    mission: Path
    fixed: tuple[Override, ...] = ()
    axes: tuple[tuple[str, tuple[Any, ...]], ...] = ()


@dataclass(frozen=True)
class PaperValue:
    """The paper's value of some metrics for the conditions ``condition`` matches
    (an :mod:`fnmatch` pattern)."""

    condition: str
    values: tuple[tuple[str, float], ...]

    def matches(self, label: str) -> bool:
        return fnmatch.fnmatchcase(label, self.condition)


@dataclass(frozen=True)
class Why:
    """Why ours differs from the paper on ``metric`` for the conditions ``condition``
    matches: the sentence the report gives beside such a disagreement."""

    condition: str
    metric: str
    text: str


@dataclass(frozen=True)
class Claim:
    """An ordering the paper states: the mean of ``metric`` over the conditions each
    pattern of ``order`` matches must not decrease along ``order``.

    ``why_not`` is the report's sentence when ours does not hold it."""

    text: str
    metric: str
    order: tuple[str, ...]
    why_not: str = ""


@dataclass(frozen=True)
class ExperimentSpec:
    """A parsed experiment file.

    Attributes
    ----------
    name : str
        The file's stem (``table1``).
    path : Path
    title : str
    seeds : int
        Default number of seeds.
    report : str
        One of :data:`REPORT_KINDS`.
    grids : tuple of Grid
    paper : tuple of PaperValue
    include : tuple of ExperimentSpec
        The experiments this one is made of (``all``); then it has no grids itself.
    metrics : tuple of str
        The metrics its report tables show.
    notes : str
        Shown under its section of the report.
    sensing : tuple of (key, value)
        Settings of a ``sensing`` report (no runs).
    why : tuple of Why
    claims : tuple of Claim
    """

    name: str
    path: Path
    title: str
    seeds: int
    report: str
    grids: tuple[Grid, ...] = ()
    paper: tuple[PaperValue, ...] = ()
    include: tuple[ExperimentSpec, ...] = ()
    metrics: tuple[str, ...] = ("entropy", "mse", "coverage", "final_altitude_m")
    notes: str = ""
    sensing: tuple[tuple[str, Any], ...] = ()
    why: tuple[Why, ...] = ()
    claims: tuple[Claim, ...] = ()

    def leaves(self) -> list[ExperimentSpec]:
        """This experiment, or the ones it includes (depth first), each once."""
        if not self.include:
            return [self]
        seen: dict[str, ExperimentSpec] = {}
        for child in self.include:
            for leaf in child.leaves():
                seen.setdefault(leaf.name, leaf)
        return list(seen.values())


def builtin_names() -> list[str]:
    """The built-in experiments (``table1``, ``fig4``, …, ``all``)."""
    return sorted(p.stem for p in BUILTIN_DIR.glob("*.toml"))


def _read(path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise MissionError(f"{path}: experiment file not found") from None
    except OSError as exc:
        raise MissionError(f"{path}: cannot read ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise MissionError(f"{path}: not valid TOML ({exc})") from None


def is_experiment_file(path: Path) -> bool:
    """Whether ``path`` is an experiment file (it has ``[experiment]``), not a mission."""
    return "experiment" in _read(path)


def find_experiment(name_or_path: str) -> Path:
    """A built-in experiment's file by name, or the file given.

    Raises
    ------
    MissionError
        Neither a built-in name nor an existing file.
    """
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise MissionError(f"{name_or_path}: no such experiment or mission file")
        return path
    builtin = BUILTIN_DIR / f"{name_or_path}.toml"
    if not builtin.is_file():
        raise MissionError(
            f"experiment {name_or_path!r}: no such built-in experiment "
            f"(choose one of {', '.join(builtin_names())}, or give a file)"
        )
    return builtin


def _unknown(where: str, got: dict[str, Any], allowed: set[str]) -> None:
    extra = sorted(set(got) - allowed)
    if extra:
        raise MissionError(
            f"{where}: unknown key {extra[0]!r} (allowed: {', '.join(sorted(allowed))})"
        )


def _overrides(where: str, table: Any) -> tuple[Override, ...]:
    if not isinstance(table, dict):
        raise MissionError(f"{where}: expected a table of 'section.key' = value")
    for key in table:
        if key.count(".") != 1:
            raise MissionError(f"{where}: key {key!r} is not section.key")
    return tuple(table.items())


def _grid(path: Path, index: int, table: Any) -> Grid:
    where = f"{path}: [[grid]] #{index + 1}"
    if not isinstance(table, dict):
        raise MissionError(f"{where}: expected a table")
    _unknown(where, table, _GRID_KEYS)
    name, mission = table.get("name"), table.get("mission")
    if not isinstance(name, str) or not name or "/" in name:
        raise MissionError(f"{where}: name = {name!r}: give a non-empty name without '/'")
    if not isinstance(mission, str):
        raise MissionError(f"{where}: mission = {mission!r}: give the mission file's path")
    mission_path = (path.parent / mission).resolve()
    if not mission_path.is_file():
        raise MissionError(f"{where}: mission = {mission!r}: no such file ({mission_path})")
    axes = []
    for key, values in _overrides(f"{where}.vary", table.get("vary", {})):
        if not isinstance(values, list) or not values:
            raise MissionError(f"{where}.vary: {key} = {values!r}: give a non-empty list")
        axes.append((key, tuple(values)))
    return Grid(name, mission_path, _overrides(f"{where}.set", table.get("set", {})), tuple(axes))


def _paper(path: Path, rows: Any) -> tuple[PaperValue, ...]:
    out = []
    for i, row in enumerate(rows if isinstance(rows, list) else [rows]):
        where = f"{path}: [[paper]] #{i + 1}"
        if not isinstance(row, dict) or not isinstance(row.get("condition"), str):
            raise MissionError(f"{where}: give condition = '<grid>/<keys>' and metric values")
        values = {k: v for k, v in row.items() if k != "condition"}
        bad = [k for k, v in values.items() if not isinstance(v, int | float)]
        if bad:
            raise MissionError(f"{where}: {bad[0]} = {values[bad[0]]!r}: expected a number")
        out.append(PaperValue(row["condition"], tuple((k, float(v)) for k, v in values.items())))
    return tuple(out)


def _strings(
    where: str, table: Any, keys: tuple[str, ...], optional: tuple[str, ...] = ()
) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise MissionError(f"{where}: expected a table")
    _unknown(where, table, {*keys, *optional})
    for key in keys:
        if key not in table:
            raise MissionError(f"{where}: give {key} = ...")
    return table


def _why(path: Path, rows: Any) -> tuple[Why, ...]:
    out = []
    for i, row in enumerate(rows):
        t = _strings(f"{path}: [[why]] #{i + 1}", row, ("condition", "metric", "text"))
        out.append(Why(str(t["condition"]), str(t["metric"]), " ".join(str(t["text"]).split())))
    return tuple(out)


def _claims(path: Path, rows: Any) -> tuple[Claim, ...]:
    out = []
    for i, row in enumerate(rows):
        where = f"{path}: [[claim]] #{i + 1}"
        t = _strings(where, row, ("text", "metric", "order"), ("why_not",))
        order = t["order"]
        if not isinstance(order, list) or len(order) < 2:
            raise MissionError(f"{where}: order = {order!r}: give two or more patterns")
        why_not = " ".join(str(t.get("why_not", "")).split())
        out.append(Claim(str(t["text"]), str(t["metric"]), tuple(map(str, order)), why_not))
    return tuple(out)


def load_experiment(name_or_path: str | Path, _seen: tuple[Path, ...] = ()) -> ExperimentSpec:
    """Parse an experiment file (or a built-in one, by name); every error names the
    file, the key and the value."""
    path = find_experiment(str(name_or_path)).resolve()
    if path in _seen:
        raise MissionError(f"{path}: includes itself")
    data = _read(path)
    head = data.get("experiment")
    if not isinstance(head, dict):
        raise MissionError(f"{path}: no [experiment] table (a mission file? sweep it with --vary)")
    _unknown(str(path), data, _TOP_KEYS)
    _unknown(f"{path}: [experiment]", head, _EXPERIMENT_KEYS)
    seeds = head.get("seeds", 5)
    if not isinstance(seeds, int) or seeds < 1:
        raise MissionError(f"{path}: [experiment] seeds = {seeds!r}: give an integer >= 1")
    report = head.get("report", "table")
    if report not in REPORT_KINDS:
        raise MissionError(
            f"{path}: [experiment] report = {report!r}: choose one of {', '.join(REPORT_KINDS)}"
        )
    include = tuple(
        load_experiment(
            name if Path(name).suffix != ".toml" else path.parent / name, (*_seen, path)
        )
        for name in head.get("include", [])
    )
    grids = tuple(_grid(path, i, g) for i, g in enumerate(data.get("grid", [])))
    names = [g.name for g in grids]
    if len(set(names)) != len(names):
        raise MissionError(f"{path}: two [[grid]] tables have the same name")
    if not grids and not include and report != "sensing":
        raise MissionError(f"{path}: give at least one [[grid]] (or include = [...])")
    metrics = head.get("metrics", list(ExperimentSpec.metrics))
    sensing = data.get("sensing", {})
    return ExperimentSpec(
        name=path.stem,
        path=path,
        title=str(head.get("title", path.stem)),
        seeds=seeds,
        report=report,
        grids=grids,
        paper=_paper(path, data.get("paper", [])),
        include=include,
        metrics=tuple(metrics),
        notes=str(head.get("notes", "")),
        sensing=tuple(sensing.items()) if isinstance(sensing, dict) else (),
        why=_why(path, data.get("why", [])),
        claims=_claims(path, data.get("claim", [])),
    )
