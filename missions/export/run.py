"""Read a run folder for export: its mission, its photos and its final beliefs.

Only what exports need is read, each file when it is first needed, so that a folder
without ``trajectory.csv`` still gives its GeoTIFFs and one without
``belief_final.npz`` its paths. Every error names the file and what to do.
"""

from __future__ import annotations

import csv
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mavlink_bridge.frames import Anchor
from missions.config import MissionConfig, MissionError, parse_mission, read_mission_file

__all__ = ["Beliefs", "ExportRun", "Photo", "load_run", "read_beliefs", "read_trajectory"]

_TRAJECTORY_INTS = ("step", "uav", "north_index", "east_index", "level")
_TRAJECTORY_FLOATS = ("north_m", "east_m", "altitude_m")


@dataclass(frozen=True)
class ExportRun:
    """A run folder and the mission it ran.

    Attributes
    ----------
    folder : Path
    config : MissionConfig
        From ``config.resolved.toml``.
    anchor : Anchor
        The field frame's origin: the field's south-west corner on the ground
        (``field.origin_lat_deg``, ``origin_lon_deg``, ``origin_alt_amsl_m``).
    missing_image : str
        The mission's terrain image (``field.image``) when it is no longer where the
        run found it (a folder moved to another machine), else empty: the ground truth
        then comes from ``belief_final.npz`` only.
    """

    folder: Path
    config: MissionConfig
    anchor: Anchor
    missing_image: str = ""

    @property
    def terrain_rebuildable(self) -> bool:
        """The ground truth can be rebuilt from the mission."""
        return not self.missing_image

    @property
    def uavs(self) -> int:
        return self.config.team.uavs

    @property
    def size_m(self) -> float:
        return self.config.field.size_m

    @property
    def cells(self) -> int:
        return self.config.field.cells


@dataclass(frozen=True)
class Photo:
    """One row of ``trajectory.csv``: where a UAV took a photo (docs/run-folder.md §4).

    Attributes
    ----------
    step, uav : int
    north_index, east_index, level : int
        The lattice pose the UAV was sent to.
    north_m, east_m : float
        Position of the photo, metres from the field's south-west corner.
    altitude_m : float
        Altitude of the photo above the field's ground (``field.origin_alt_amsl_m``).
    """

    step: int
    uav: int
    north_index: int
    east_index: int
    level: int
    north_m: float
    east_m: float
    altitude_m: float


@dataclass(frozen=True, eq=False)
class Beliefs:
    """The arrays of ``belief_final.npz`` (docs/run-folder.md §6).

    Attributes
    ----------
    belief : ndarray, shape (uavs, cells, cells), float64
        Each UAV's final P(m = 1); row 0 is the north edge.
    truth : ndarray, shape (cells, cells), uint8
        Ground truth, 1 = vegetation (rebuilt from the mission when the archive lacks
        it).
    truth_from : str
        ``"belief_final.npz"`` or ``"config.resolved.toml"`` (rebuilt).
    """

    belief: np.ndarray
    truth: np.ndarray
    truth_from: str


def load_run(folder: str | Path) -> ExportRun:
    """The run folder's mission, from its ``config.resolved.toml``.

    Raises
    ------
    MissionError
        No such folder, an experiment folder, no ``config.resolved.toml``, or one that
        is not a valid mission.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise MissionError(f"{folder}: no such run folder")
    resolved = folder / "config.resolved.toml"
    if not resolved.is_file():
        if (folder / "experiment.json").is_file():
            raise MissionError(
                f"{folder}: an experiment folder; export one of its run folders "
                f"(e.g. {folder / '<condition>' / 'seed0'})"
            )
        raise MissionError(
            f"{folder}: not a run folder (no config.resolved.toml); give a folder "
            "written by uavsense sim, fly or replay"
        )
    data = read_mission_file(resolved)
    try:
        cfg, missing = parse_mission(data, base=folder.resolve()), ""
    except MissionError:
        # A folder moved off the machine that ran it keeps an absolute field.image
        # that no longer exists; the geometry an export needs does not depend on it.
        field = data.get("field")
        if not isinstance(field, dict) or field.get("terrain") not in ("image", "mask"):
            raise
        geometry_only = {**data, "field": {**field, "terrain": "synthetic", "image": ""}}
        cfg = parse_mission(geometry_only, base=folder.resolve())
        missing = str(field.get("image") or "(unset)")
    f = cfg.field
    anchor = Anchor(f.origin_lat_deg, f.origin_lon_deg, f.origin_alt_amsl_m)
    return ExportRun(folder, cfg, anchor, missing)


def _photo(path: Path, line: int, row: dict[str, str]) -> Photo:
    def number(name: str, kind: type[int] | type[float]) -> int | float:
        text = row.get(name) or ""
        try:
            return kind(text)
        except ValueError:
            raise MissionError(
                f"{path}, line {line}: column {name} = {text!r} is not a number "
                "(a damaged file? it is written by uavsense sim, fly and replay)"
            ) from None

    ints = [int(number(name, int)) for name in _TRAJECTORY_INTS]
    floats = [float(number(name, float)) for name in _TRAJECTORY_FLOATS]
    return Photo(*ints, *floats)


def read_trajectory(run: ExportRun) -> tuple[Photo, ...]:
    """Every photo of ``trajectory.csv``, in step order and, within a step, UAV order.

    Raises
    ------
    MissionError
        The file is missing, has no rows, lacks a column, or names a UAV the mission
        does not have.
    """
    path = run.folder / "trajectory.csv"
    try:
        with path.open(newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            missing = [c for c in (*_TRAJECTORY_INTS, *_TRAJECTORY_FLOATS)
                       if c not in (reader.fieldnames or ())]  # fmt: skip
            if missing:
                raise MissionError(
                    f"{path}: no column {missing[0]} (expected the columns of "
                    "docs/run-folder.md §4)"
                )
            photos = [_photo(path, i + 2, row) for i, row in enumerate(reader)]
    except FileNotFoundError:
        raise MissionError(
            f"{path}: missing; the paths, .plan and .waypoints come from it (export "
            "--geotiff alone needs only belief_final.npz)"
        ) from None
    if not photos:
        raise MissionError(f"{path}: no photo rows (the run stopped before step 0)")
    bad = next((p for p in photos if not 0 <= p.uav < run.uavs), None)
    if bad is not None:
        raise MissionError(
            f"{path}: UAV {bad.uav} at step {bad.step}, but the mission has team.uavs = "
            f"{run.uavs} (the trajectory and config.resolved.toml are of different runs?)"
        )
    return tuple(sorted(photos, key=lambda p: (p.step, p.uav)))


def _rebuilt_truth(run: ExportRun, path: Path) -> np.ndarray:
    if not run.terrain_rebuildable:
        raise MissionError(
            f"{path}: no 'truth' array, and field.image = {run.missing_image!r} of "
            "config.resolved.toml is not there to rebuild it (copy the image back)"
        )
    from missions.build import Streams, build_terrain

    # The terrain is the first stream of the mission's seed: the run's own truth.
    streams = Streams.from_seed(run.config.mission.seed, run.uavs)
    return build_terrain(run.config, streams.terrain)


def read_beliefs(run: ExportRun) -> Beliefs:
    """The final beliefs of ``belief_final.npz``, and the ground truth (from the
    archive, or rebuilt from the mission when the archive lacks it).

    Raises
    ------
    MissionError
        The archive is missing or unreadable, or its arrays do not fit the mission.
    """
    path = run.folder / "belief_final.npz"
    try:
        with np.load(path) as d:
            arrays = {k: d[k] for k in d.files}
    except FileNotFoundError:
        raise MissionError(
            f"{path}: missing (written when a run ends); the GeoTIFFs need it"
        ) from None
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise MissionError(f"{path}: not a NumPy archive ({exc})") from None
    cells = run.cells
    belief = arrays.get("belief")
    if belief is None or belief.ndim != 3 or belief.shape[1:] != (cells, cells):
        shape = "none" if belief is None else "x".join(map(str, belief.shape))
        raise MissionError(
            f"{path}: 'belief' is {shape}, expected (team.uavs, field.cells, field.cells) "
            f"= ({run.uavs}, {cells}, {cells})"
        )
    truth, source = arrays.get("truth"), "belief_final.npz"
    if truth is None:
        truth, source = _rebuilt_truth(run, path), "config.resolved.toml"
    if truth.shape != (cells, cells):
        raise MissionError(f"{path}: 'truth' is {truth.shape}, expected ({cells}, {cells})")
    return Beliefs(belief, np.asarray(truth, dtype=np.uint8), source)
