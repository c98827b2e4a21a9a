"""The run folder: every output of a mission, written as the run goes (docs/run-folder.md).

:meth:`RunFolder.create` builds the mission's world first (every input error before
any file exists), then makes the folder with ``config.resolved.toml`` and
``ground_truth.png``. :meth:`RunFolder.step` appends one flushed row per UAV (and a
team row) to ``metrics.csv`` and ``trajectory.csv``, and the maps' changed boxes to
``belief_steps.bin``, after every step, so a crash or Ctrl-C keeps every step done.
:meth:`RunFolder.finish` writes ``belief_final.npz``, the plots and ``summary.json`` —
also when the run was interrupted (``"interrupted": true``), and shielded from a second
Ctrl-C or SIGTERM while it writes. Other tables of a run (``flight.csv``) are opened
with :meth:`RunFolder.table`.
"""

from __future__ import annotations

import csv
import json
import math
import platform
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from autonomy.kernels import COMPILED_METRICS
from autonomy.loop import StepDone
from autonomy.team import AgentState
from missions import atomic
from missions.belief_steps import FILE_NAME as BELIEF_STEPS
from missions.belief_writer import BeliefStepsWriter
from missions.build import World, build_world
from missions.config import MissionConfig, MissionError, dumps_toml
from missions.npz import save_npz
from missions.signals import shielded

__all__ = ["METRICS_COLUMNS", "TRAJECTORY_COLUMNS", "RunFolder", "Table", "prepare_out_dir"]

METRICS_COLUMNS = (
    "step",
    "uav",
    "entropy",
    "mse",
    "coverage",
    "altitude_m",
    "x_m",
    "y_m",
    "misalignment",
)
TRAJECTORY_COLUMNS = (
    "step",
    "uav",
    "north_index",
    "east_index",
    "level",
    "north_m",
    "east_m",
    "altitude_m",
)


_TEAM_MEANS = ("entropy", "mse", "coverage", "altitude_m")  # a team row's means over UAVs


def _num(v: float | None) -> str:
    return "" if v is None or (isinstance(v, float) and math.isnan(v)) else repr(float(v))


def prepare_out_dir(out_dir: Path, *, overwrite: bool = False) -> None:
    """Create the run folder; refuse one that already holds a run unless ``overwrite``."""
    if out_dir.exists():
        if not out_dir.is_dir():
            raise MissionError(f"--out {out_dir}: exists and is not a folder")
        if any(out_dir.iterdir()) and not overwrite:
            raise MissionError(
                f"--out {out_dir}: folder is not empty (choose another, or pass --overwrite)"
            )
    out_dir.mkdir(parents=True, exist_ok=True)


class Table:
    """A CSV file of the run folder that gains flushed rows as the run goes."""

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path = path
        self._file: IO[str] = open(path, "w", newline="", encoding="utf-8")
        self._writer = csv.writer(self._file)
        self._writer.writerow(columns)

    def write(self, rows: Sequence[Sequence[object]]) -> None:
        """Append rows and flush them (a crash keeps them)."""
        self._writer.writerows(rows)
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def _final(states: Sequence[AgentState], misalignment: float | None) -> dict[str, float]:
    def mean(k: str) -> float:
        return float(np.mean([getattr(s, k) for s in states]))

    out = {k: mean(k) for k in ("entropy", "mse", "coverage")}
    out["altitude_m"] = mean("altitude_m")
    out["mean_altitude_m"] = out["altitude_m"]
    if misalignment is not None:
        out["misalignment"] = float(misalignment)
    return out


def _start(states: Sequence[AgentState]) -> list[dict[str, Any]]:
    return [
        {
            "uav": s.uav,
            "north_index": s.pose.north,
            "east_index": s.pose.east,
            "level": s.pose.level,
            "north_m": s.north_m,
            "east_m": s.east_m,
            "altitude_m": s.altitude_m,
        }
        for s in states
    ]


class RunFolder:
    """The folder of one run and everything written into it.

    Use :meth:`create`. Attributes: ``world`` (the mission's objects), ``out_dir``,
    ``steps`` (one ``(step, states, misalignment)`` per completed step).
    """

    def __init__(self, world: World, out_dir: Path, *, beliefs: bool = True) -> None:
        self.world = world
        self.out_dir = out_dir
        self.steps: list[tuple[int, tuple[AgentState, ...], float | None]] = []
        self._team_rows = world.config.team.uavs > 1
        self._tables: list[Table] = []
        self._metrics = self.table("metrics.csv", METRICS_COLUMNS)
        self._trajectory = self.table("trajectory.csv", TRAJECTORY_COLUMNS)
        self._beliefs = (
            BeliefStepsWriter(out_dir / BELIEF_STEPS, world.terrain, len(world.team.agents))
            if beliefs
            else None
        )

    @classmethod
    def create(
        cls,
        cfg: MissionConfig,
        out_dir: Path,
        *,
        overwrite: bool,
        tool: str,
        plots: bool = True,
        beliefs: bool = True,
    ) -> RunFolder:
        """Build the world (every input error before any file), then create the run
        folder with the resolved config and (with ``plots``) the ground-truth picture.
        ``beliefs``: record every step's maps in ``belief_steps.bin``."""
        world = build_world(cfg)
        prepare_out_dir(out_dir, overwrite=overwrite)
        atomic.write_text(
            out_dir / "config.resolved.toml",
            dumps_toml(cfg, header=f"Mission as run by {tool} (every default filled in)."),
        )
        if plots:
            cls._plot_ground_truth(world, out_dir)
        return cls(world, out_dir, beliefs=beliefs)

    @staticmethod
    def _plot_ground_truth(world: World, out_dir: Path) -> None:
        from missions import report  # matplotlib only when plotting

        report.plot_map(
            out_dir / "ground_truth.png",
            world.terrain,
            title="ground truth",
            size_m=world.field.size_m,
            cmap="Greens",
        )

    def path(self, name: str) -> Path:
        """A file of the run folder (for outputs that write themselves: logs, tlogs)."""
        return self.out_dir / name

    def table(self, name: str, columns: Sequence[str]) -> Table:
        """A CSV table of the run folder; closed by :meth:`finish`."""
        table = Table(self.out_dir / name, columns)
        self._tables.append(table)
        return table

    @property
    def steps_done(self) -> int:
        """The last completed step (-1 before step 0)."""
        return self.steps[-1][0] if self.steps else -1

    def step(self, done: StepDone) -> None:
        """The rows of one completed step (and, for a team, its misalignment)."""
        misalignment = self.world.team.misalignment() if self._team_rows else None
        metrics: list[tuple[object, ...]] = []
        trajectory: list[tuple[object, ...]] = []
        for s in done.states:
            position = (_num(s.north_m), _num(s.east_m))
            metrics.append(
                (
                    done.step,
                    s.uav,
                    _num(s.entropy),
                    _num(s.mse),
                    _num(s.coverage),
                    _num(s.altitude_m),
                    *position,
                    "",
                )
            )
            trajectory.append(
                (
                    done.step,
                    s.uav,
                    s.pose.north,
                    s.pose.east,
                    s.pose.level,
                    *position,
                    _num(s.altitude_m),
                )
            )
        if misalignment is not None:
            # One mean a row of a (metrics, UAVs) array: each row reduced as np.mean
            # reduces a list of its values, in one call instead of four.
            values = [[getattr(s, k) for s in done.states] for k in _TEAM_MEANS]
            means = (_num(float(m)) for m in np.mean(values, axis=1))
            metrics.append((done.step, -1, *means, "", "", _num(misalignment)))
        self._metrics.write(metrics)
        self._trajectory.write(trajectory)
        if self._beliefs is not None:
            self._beliefs.step(done.step, self.world.team.agents)
        self.steps.append((done.step, done.states, misalignment))

    def finish(
        self,
        *,
        loop_s: float,
        wall_s: float,
        interrupted: bool,
        plots: bool,
        extra: dict[str, Any] | None = None,
    ) -> dict[str, Any]:
        """Close the tables, write the final beliefs, the plots and ``summary.json``
        (with ``extra`` merged in); a Ctrl-C or SIGTERM meanwhile waits until the
        summary exists. Returns the summary."""
        with shielded():
            for table in self._tables:
                table.close()
            # The recording process finishes its file (a team fusing whole maps
            # leaves it a tenth of a second behind) while the final files are written.
            if self._beliefs is not None:
                self._beliefs.end()
            try:
                self._write_beliefs()
                if plots and self.steps:
                    self._plot()
            finally:  # the process is waited for (and the ring closed) whatever happens
                recording_error = None if self._beliefs is None else self._beliefs.close()
            summary = self._summary(loop_s, wall_s, interrupted) | (extra or {})
            if recording_error is not None:
                summary["belief_steps_error"] = recording_error
            self.write_json("summary.json", summary)
        return summary

    def write_json(self, name: str, data: dict[str, Any]) -> None:
        """A JSON file, replaced atomically (never half-written)."""
        atomic.write_text(self.out_dir / name, json.dumps(data, indent=2, allow_nan=False) + "\n")

    def _write_beliefs(self) -> None:
        agents = self.world.team.agents
        with atomic.replacing(self.out_dir / "belief_final.npz") as tmp:
            save_npz(
                tmp,
                belief=np.stack([a.mapper.belief for a in agents]),
                observed=np.stack([a.mapper.observed for a in agents]),
                truth=self.world.terrain,
            )

    def _summary(self, loop_s: float, wall_s: float, interrupted: bool) -> dict[str, Any]:
        cfg, world = self.world.config, self.world
        last = self.steps[-1] if self.steps else None
        misalign = last[2] if last is not None else None
        altitudes = [s.altitude_m for _, states, _ in self.steps for s in states]
        exact = [a.metrics.exact() for a in world.team.agents]
        done = max(self.steps_done, 0)
        return {
            "mission": cfg.mission.name,
            "seed": cfg.mission.seed,
            "uavs": cfg.team.uavs,
            "planner": cfg.planner.kind,
            "lbp": cfg.mapping.lbp,
            "weights": cfg.mapping.weights,
            "fov_deg": cfg.sensor.fov_deg,
            "steps": done,
            "steps_planned": cfg.mission.steps,
            "interrupted": interrupted,
            "final": _final(last[1], misalign) if last is not None else {},
            "final_exact": {
                k: float(np.mean([e[i] for e in exact]))
                for i, k in enumerate(("entropy", "mse", "coverage"))
            },
            "mean_altitude_m": float(np.mean(altitudes)) if altitudes else None,
            "exchanges": world.team.exchanges,
            "start": _start(self.steps[0][1]) if self.steps else [],
            "sweep_level": world.sweep_level if cfg.planner.kind == "sweep" else None,
            "terrain_vegetation_fraction": float(world.terrain.mean()),
            "wall_s": wall_s,
            "loop_s": loop_s,
            "ms_per_step": 1e3 * loop_s / max(done, 1),
            "versions": {
                "python": platform.python_version(),
                "numpy": np.__version__,
                # Which metric refresh ran: its entropies differ by about 1e-9 relative.
                "compiled_metrics": COMPILED_METRICS,
            },
        }

    def _plot(self) -> None:
        from missions import report  # matplotlib only when plotting

        agents = self.world.team.agents
        size = self.world.field.size_m
        labels = [f"UAV {a.uav_id}" for a in agents]
        report.plot_maps(
            self.out_dir / "belief_final.png",
            [a.mapper.belief for a in agents],
            titles=[f"belief, {lab}" for lab in labels],
            size_m=size,
        )
        steps = np.array([r[0] for r in self.steps])
        series = {
            k: np.array([[getattr(s, k) for s in states] for _, states, _ in self.steps])
            for k in ("entropy", "mse", "coverage", "altitude_m")
        }
        report.plot_curves(self.out_dir, steps, series, labels)
        tracks = [
            np.array([[st[i].north_m, st[i].east_m, st[i].altitude_m] for _, st, _ in self.steps])
            for i in range(len(agents))
        ]
        report.plot_trajectory3d(self.out_dir / "trajectory3d.png", tracks, labels, size)
