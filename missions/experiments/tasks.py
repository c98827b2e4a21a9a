"""From an experiment to its runs: conditions (grid points) × seeds, each run a task
that carries its whole resolved mission, so that any worker can run it alone."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from missions.config import (
    MissionConfig,
    MissionError,
    Override,
    dumps_toml,
    format_override,
    load_mission,
)
from missions.experiments.spec import ExperimentSpec, Grid

__all__ = [
    "Condition",
    "Task",
    "condition_order",
    "conditions_from_vary",
    "grid_conditions",
    "plan_runs",
    "vary_runs",
]


def _spell(value: Any) -> str:
    """A varied value as a condition's name shows it: strings bare, others as TOML."""
    return value if isinstance(value, str) else format_override(("v.v", value))[4:]


@dataclass(frozen=True)
class Condition:
    """One point of a grid: the overrides it applies and its name.

    Attributes
    ----------
    settings : tuple of (key, value)
        The varied keys and their values (a value from ``--vary`` is TOML text).
    grid : str
        Name of its grid ("" for a mission file swept with ``--vary``).
    fixed : tuple of Override
        The grid's fixed overrides, applied before ``settings``.
    """

    settings: tuple[tuple[str, Any], ...]
    grid: str = ""
    fixed: tuple[Override, ...] = ()

    @property
    def key_label(self) -> str:
        """The varied keys, e.g. ``kind-ig_fov_deg-30`` (``base`` when none)."""
        if not self.settings:
            return "base"
        return "_".join(f"{k.split('.')[-1]}-{_spell(v)}" for k, v in self.settings)

    @property
    def label(self) -> str:
        """``<grid>/<varied keys>``; a grid that varies nothing is named by its grid
        alone; outside a grid, just the varied keys."""
        if self.grid:
            return f"{self.grid}/{self.key_label}" if self.settings else self.grid
        return self.key_label

    @property
    def overrides(self) -> list[Override | str]:
        varied: list[Override | str] = [
            f"{k}={v}" if isinstance(v, str) and not self.grid else (k, v) for k, v in self.settings
        ]
        return [*self.fixed, *varied]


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


def grid_conditions(grid: Grid) -> list[Condition]:
    """A grid's points in file order (the last varied key changes fastest)."""
    axes = [[(key, v) for v in values] for key, values in grid.axes]
    return [Condition(tuple(c), grid.name, grid.fixed) for c in itertools.product(*axes)]


@dataclass(frozen=True)
class Task:
    """One run of an experiment.

    Attributes
    ----------
    experiment : str
        The experiment it belongs to (its subfolder in an ``all`` run; "" alone).
    condition : str
        Condition label.
    seed : int
    config : MissionConfig
        The resolved mission, seed included.
    run_dir : Path
        Relative to the experiment's output folder.
    """

    experiment: str
    condition: str
    seed: int
    config: MissionConfig
    run_dir: Path

    @property
    def resolved_toml(self) -> str:
        """The config as its run folder's ``config.resolved.toml`` ends (for --resume)."""
        return dumps_toml(self.config)


def _seeded(
    mission: Path,
    overrides: Sequence[Override | str],
    seeds: int,
    first_seed: int | None,
) -> list[tuple[int, MissionConfig]]:
    """The condition's mission for each seed, each validated (errors name the key)."""
    base = load_mission(mission, overrides)
    seed0 = base.mission.seed if first_seed is None else first_seed
    # The seed is no input of any other key's check or default: replacing it is
    # loading the file again with --set mission.seed=k, without the cost.
    return [
        (seed0 + k, replace(base, mission=replace(base.mission, seed=seed0 + k)))
        for k in range(seeds)
    ]


def plan_runs(
    spec: ExperimentSpec,
    *,
    seeds: int | None = None,
    first_seed: int | None = None,
    base_overrides: Sequence[Override | str] = (),
    prefix: str = "",
) -> list[Task]:
    """Every run of ``spec`` (or of the experiments it includes), validated before any
    runs: a bad value fails here with the key it names.

    ``base_overrides`` (``--set``) apply to every condition, after the grid's own.
    ``prefix`` is put before the run folders (an included experiment's name).
    """
    if seeds is not None and seeds < 1:
        raise MissionError(f"--seeds {seeds}: must be at least 1")
    tasks: list[Task] = []
    if spec.include:
        for leaf in spec.leaves():
            tasks += plan_runs(
                leaf,
                seeds=seeds,
                first_seed=first_seed,
                base_overrides=base_overrides,
                prefix=leaf.name,
            )
        return tasks
    n = seeds or spec.seeds
    for grid in spec.grids:
        for cond in grid_conditions(grid):
            overrides = [*cond.overrides, *base_overrides]
            for seed, cfg in _seeded(grid.mission, overrides, n, first_seed):
                keys = cond.key_label if cond.settings else ""
                run_dir = Path(prefix, grid.name, keys, f"seed{seed}")
                tasks.append(Task(prefix, cond.label, seed, cfg, run_dir))
    return tasks


def vary_runs(
    mission: Path,
    conditions: Sequence[Condition],
    *,
    seeds: int,
    first_seed: int | None = None,
    base_overrides: Sequence[Override | str] = (),
) -> list[Task]:
    """The runs of a mission file swept with ``--vary`` (no grid, no prefix)."""
    if seeds < 1:
        raise MissionError(f"--seeds {seeds}: must be at least 1")
    return [
        Task("", cond.label, seed, cfg, Path(cond.label, f"seed{seed}"))
        for cond in conditions
        for seed, cfg in _seeded(mission, [*base_overrides, *cond.overrides], seeds, first_seed)
    ]


def condition_order(tasks: Sequence[Task]) -> dict[str, list[str]]:
    """Per experiment ("" for a single one), its condition labels in run order."""
    order: dict[str, list[str]] = {}
    for t in tasks:
        labels = order.setdefault(t.experiment, [])
        if t.condition not in labels:
            labels.append(t.condition)
    return order
