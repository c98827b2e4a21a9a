"""The run folder, written as the run goes (ARCHITECTURE.md "Outputs").

``metrics.csv`` and ``trajectory.csv`` gain one flushed row per step and UAV, so a
crash or Ctrl-C keeps every step done; ``summary.json`` and ``belief_final.npz`` are
written at the end, also when the run was interrupted (``"interrupted": true``).

``metrics.csv`` columns: ``step, uav, entropy, mse, coverage, altitude_m, x_m, y_m,
misalignment`` — ``x_m`` north and ``y_m`` east of the field's south-west corner.
With several UAVs each step also has a team row with ``uav = -1``: the means over the
UAVs' own maps and the misalignment between them (empty in per-UAV rows).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from autonomy.team import AgentState

__all__ = ["METRICS_COLUMNS", "TRAJECTORY_COLUMNS", "RunWriter"]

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


def _num(v: float) -> str:
    return "" if v is None or (isinstance(v, float) and math.isnan(v)) else repr(float(v))


class RunWriter:
    """Streams a run's per-step results into its folder.

    Parameters
    ----------
    out_dir : Path
        Existing, empty run folder.
    """

    def __init__(self, out_dir: Path) -> None:
        self.out_dir = out_dir
        self._metrics_f = open(out_dir / "metrics.csv", "w", newline="", encoding="utf-8")
        self._traj_f = open(out_dir / "trajectory.csv", "w", newline="", encoding="utf-8")
        self._metrics = csv.writer(self._metrics_f)
        self._traj = csv.writer(self._traj_f)
        self._metrics.writerow(METRICS_COLUMNS)
        self._traj.writerow(TRAJECTORY_COLUMNS)
        self.rows: list[tuple[int, list[AgentState], float]] = []

    def step(self, step: int, states: list[AgentState], misalignment: float | None) -> None:
        for s in states:
            self._metrics.writerow(
                (
                    step,
                    s.uav,
                    _num(s.entropy),
                    _num(s.mse),
                    _num(s.coverage),
                    _num(s.altitude_m),
                    _num(s.north_m),
                    _num(s.east_m),
                    "",
                )
            )
            self._traj.writerow(
                (
                    step,
                    s.uav,
                    s.pose.north,
                    s.pose.east,
                    s.pose.level,
                    _num(s.north_m),
                    _num(s.east_m),
                    _num(s.altitude_m),
                )
            )
        if misalignment is not None:
            self._metrics.writerow(
                (
                    step,
                    -1,
                    *(
                        _num(float(np.mean([getattr(s, k) for s in states])))
                        for k in ("entropy", "mse", "coverage", "altitude_m")
                    ),
                    "",
                    "",
                    _num(misalignment),
                )
            )
        self._metrics_f.flush()
        self._traj_f.flush()
        self.rows.append((step, states, np.nan if misalignment is None else misalignment))

    def close(self) -> None:
        self._metrics_f.close()
        self._traj_f.close()

    def write_json(self, name: str, data: dict[str, Any]) -> None:
        tmp = self.out_dir / (name + ".tmp")
        tmp.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        tmp.replace(self.out_dir / name)
