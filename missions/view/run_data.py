"""A run folder as the view reads it: its mission, the rows so far and the maps of any
step, also while the run is writing them (docs/run-folder.md).

:class:`RunData` reads ``config.resolved.toml`` once, then :meth:`RunData.poll` takes
the rows of ``metrics.csv`` and ``trajectory.csv`` and the steps of
``belief_steps.bin`` written since the last call. Only whole steps are shown: a step
counts once its maps are recorded and its rows are in both tables.
"""

from __future__ import annotations

import csv
import io
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from missions.belief_steps import FILE_NAME as BELIEF_STEPS
from missions.belief_steps import BeliefHistory
from missions.config import MissionError

__all__ = ["MissionFacts", "RunData", "StepRow"]


@dataclass(frozen=True)
class MissionFacts:
    """What the view needs of a run's mission (from ``config.resolved.toml``).

    Attributes
    ----------
    name : str
    tool : str
        The command that wrote the run (``uavsense sim``, ``uavsense fly`` …).
    uavs, cells, steps_planned : int
    size_m : float
        The field's side.
    fov_deg : float
    """

    name: str
    tool: str
    uavs: int
    cells: int
    size_m: float
    fov_deg: float
    steps_planned: int

    @classmethod
    def read(cls, run_dir: Path) -> MissionFacts:
        path = run_dir / "config.resolved.toml"
        try:
            text = path.read_text(encoding="utf-8")
            cfg = tomllib.loads(text)
        except FileNotFoundError:
            raise MissionError(
                f"{run_dir}: not a run folder (no config.resolved.toml); give the folder "
                "that uavsense sim, fly or replay wrote"
            ) from None
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise MissionError(f"{path}: unreadable ({exc})") from None
        first = text.splitlines()[0] if text else ""
        tool = first.removeprefix("# Mission as run by ").split(" (")[0] or "uavsense"
        return cls(
            name=str(cfg["mission"]["name"]),
            tool=tool,
            uavs=int(cfg["team"]["uavs"]),
            cells=int(cfg["field"]["cells"]),
            size_m=float(cfg["field"]["size_m"]),
            fov_deg=float(cfg["sensor"]["fov_deg"]),
            steps_planned=int(cfg["mission"]["steps"]),
        )


# One step's numbers per UAV (and the team's), as the page plots them.
StepRow = dict[str, Any]


class _Tail:
    """A CSV file read as it grows: whole lines only."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._offset = 0
        self._columns: list[str] | None = None

    def rows(self) -> list[dict[str, str]]:
        try:
            with open(self.path, "rb") as f:
                f.seek(self._offset)
                data = f.read()
        except FileNotFoundError:
            return []
        whole = data[: data.rfind(b"\n") + 1]
        self._offset += len(whole)
        lines = whole.decode("utf-8").splitlines()
        if self._columns is None and lines:
            self._columns = next(csv.reader([lines.pop(0)]))
        if not lines or self._columns is None:
            return []
        return list(csv.DictReader(io.StringIO("\n".join(lines)), fieldnames=self._columns))


def _num(text: str) -> float | None:
    if text == "":
        return None
    value = float(text)
    return None if math.isnan(value) else value


class RunData:
    """One run folder, read as it grows.

    Parameters
    ----------
    run_dir : Path

    Attributes
    ----------
    facts : MissionFacts
    history : BeliefHistory or None
        The maps of every step (None until ``belief_steps.bin`` has its header, or
        for a run folder written before it existed).
    steps : list of StepRow
        Per whole step: ``{"step", "uavs": [per UAV: entropy, mse, coverage,
        altitude_m, north_m, east_m, north_index, east_index, level, footprint],
        "team": {... and misalignment} or None}``.
    complete : bool
        The run has ended (``summary.json`` exists).

    Raises
    ------
    MissionError
        Not a run folder.
    """

    def __init__(self, run_dir: Path) -> None:
        self.run_dir = run_dir
        self.facts = MissionFacts.read(run_dir)
        # Which run this is: a page that reconnects to another one reloads.
        config = run_dir / "config.resolved.toml"
        self.run_id = f"{run_dir.resolve()}@{config.stat().st_mtime_ns}"
        self.history: BeliefHistory | None = None
        self.steps: list[StepRow] = []
        self.complete = False
        self.summary: dict[str, Any] | None = None
        self._metrics = _Tail(run_dir / "metrics.csv")
        self._trajectory = _Tail(run_dir / "trajectory.csv")
        self._pending_metrics: dict[int, list[dict[str, str]]] = {}
        self._pending_poses: dict[int, list[dict[str, str]]] = {}
        self.poll()

    def close(self) -> None:
        if self.history is not None:
            self.history.close()

    @property
    def steps_done(self) -> int:
        """The last whole step (−1 before step 0)."""
        return len(self.steps) - 1

    def poll(self) -> int:
        """Read what the run wrote since the last call; returns :attr:`steps_done`."""
        complete = (self.run_dir / "summary.json").exists()  # before the files: no race
        if self.history is None:
            self._open_history()
        recorded = self.history.poll() if self.history is not None else math.inf
        for row in self._metrics.rows():
            self._pending_metrics.setdefault(int(row["step"]), []).append(row)
        for row in self._trajectory.rows():
            self._pending_poses.setdefault(int(row["step"]), []).append(row)
        n = self.facts.uavs
        while True:
            step = len(self.steps)
            poses = self._pending_poses.get(step, [])
            rows = self._pending_metrics.get(step, [])
            uav_rows = [r for r in rows if r["uav"] != "-1"]
            team_ready = n == 1 or len(rows) > len(uav_rows)
            # While the run goes, a step shows once its maps are recorded too; a run
            # that ended shows every row, even past a recording that failed.
            unrecorded = step > recorded and not complete
            if unrecorded or len(poses) < n or len(uav_rows) < n or not team_ready:
                break
            self.steps.append(self._step_row(step, uav_rows, rows, poses))
            del self._pending_poses[step], self._pending_metrics[step]
        if complete and not self.complete:
            self.complete = True
            self.summary = json.loads((self.run_dir / "summary.json").read_text("utf-8"))
        return self.steps_done

    def _open_history(self) -> None:
        path = self.run_dir / BELIEF_STEPS
        try:
            self.history = BeliefHistory(path)
        except (FileNotFoundError, ValueError, json.JSONDecodeError):
            self.history = None  # not yet written (or a run folder of an older version)

    def _step_row(
        self,
        step: int,
        uav_rows: list[dict[str, str]],
        rows: list[dict[str, str]],
        poses: list[dict[str, str]],
    ) -> StepRow:
        fps = self.history.footprints[step] if self.history is not None else None
        uavs = []
        for m, p in zip(
            sorted(uav_rows, key=lambda r: int(r["uav"])),
            sorted(poses, key=lambda r: int(r["uav"])),
            strict=True,
        ):
            i = int(m["uav"])
            uavs.append(
                {
                    "uav": i,
                    "entropy": _num(m["entropy"]),
                    "mse": _num(m["mse"]),
                    "coverage": _num(m["coverage"]),
                    "altitude_m": _num(m["altitude_m"]),
                    "north_m": _num(p["north_m"]),
                    "east_m": _num(p["east_m"]),
                    "north_index": int(p["north_index"]),
                    "east_index": int(p["east_index"]),
                    "level": int(p["level"]),
                    "footprint": list(fps[i]) if fps is not None else None,
                }
            )
        team = None
        for r in rows:
            if r["uav"] == "-1":
                team = {
                    k: _num(r[k])
                    for k in ("entropy", "mse", "coverage", "altitude_m", "misalignment")
                }
        return {"step": step, "uavs": uavs, "team": team}
