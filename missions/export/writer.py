"""Which files an export writes, and where (docs/exports.md).

Every input is read and checked before the first file is written, so an export that
fails writes nothing; each file is written whole or not at all, replacing an earlier
export of the same name.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path

from missions.config import MissionError
from missions.export.geojson import write_geojson
from missions.export.mission_items import uav_missions
from missions.export.mp_waypoints import write_waypoints
from missions.export.qgc_plan import FIRMWARE_TYPES, write_plan
from missions.export.run import (
    Beliefs,
    ExportRun,
    Photo,
    load_run,
    read_beliefs,
    read_trajectory,
)

__all__ = ["FORMATS", "ExportResult", "export_run"]

FORMATS = ("geotiff", "geojson", "plan", "waypoints")


@dataclass(frozen=True)
class ExportResult:
    """What an export wrote.

    Attributes
    ----------
    out_dir : Path
    files : tuple of Path
        In the order written.
    notes : tuple of str
        What was left out and why (a GeoTIFF without rasterio when no format was
        asked for).
    """

    out_dir: Path
    files: tuple[Path, ...]
    notes: tuple[str, ...] = ()


def _wanted(formats: Collection[str] | None) -> tuple[set[str], bool]:
    """The formats to write, and whether they were asked for by name."""
    if formats is None or not formats:
        return set(FORMATS), False
    unknown = sorted(set(formats) - set(FORMATS))
    if unknown:
        raise MissionError(f"export format {unknown[0]!r}: one of {', '.join(FORMATS)}")
    return set(formats), True


def _inputs(
    run: ExportRun, wanted: set[str], named: bool
) -> tuple[Beliefs | None, tuple[Photo, ...], list[str]]:
    """The beliefs (for GeoTIFFs) and photos (for the rest) the formats need. Without
    formats named, a format whose input is missing is left out with a note, unless
    that leaves nothing."""
    beliefs: Beliefs | None = None
    photos: tuple[Photo, ...] = ()
    notes: list[str] = []
    errors: list[MissionError] = []
    if "geotiff" in wanted:
        from missions.export.geotiff import require_rasterio

        try:
            require_rasterio()
            beliefs = read_beliefs(run)
        except MissionError as exc:
            errors.append(exc)
            notes.append(f"GeoTIFFs left out: {exc}")
    paths = wanted & {"geojson", "plan", "waypoints"}
    if paths:
        try:
            photos = read_trajectory(run)
        except MissionError as exc:
            errors.append(exc)
            notes.append(f"{', '.join(f for f in FORMATS if f in paths)} left out: {exc}")
    if errors and (named or (beliefs is None and not photos)):
        raise errors[0]
    return beliefs, photos, notes


def export_run(
    folder: str | Path,
    out_dir: str | Path | None = None,
    formats: Collection[str] | None = None,
    *,
    autopilot: str = "px4",
    hold_s: float = 0.0,
    home_alt_amsl_m: float | None = None,
    north_up: bool = False,
) -> ExportResult:
    """Export a run folder of ``sim``, ``fly`` or ``replay``.

    Parameters
    ----------
    folder : str or Path
        The run folder.
    out_dir : str or Path, optional
        Where the files go (``FOLDER/export`` by default; made if missing).
    formats : collection of str, optional
        Any of :data:`FORMATS`. By default all of them, leaving out (with a note) those
        whose input is missing: the GeoTIFFs without rasterio or ``belief_final.npz``,
        the rest without ``trajectory.csv``.
    autopilot : {"px4", "ardupilot"}
        The ``.plan``'s ``firmwareType``.
    hold_s, home_alt_amsl_m
        See :func:`~missions.export.mission_items.uav_missions`.
    north_up : bool
        North-up GeoTIFFs (see :mod:`missions.export.geotiff`).

    Raises
    ------
    MissionError
        A folder that is not a run folder, a file a format needs that is missing or
        damaged (any, when formats are named), rasterio missing for ``"geotiff"``, a
        bad option.
    """
    wanted, named = _wanted(formats)
    if autopilot not in FIRMWARE_TYPES:
        raise MissionError(f"--autopilot {autopilot!r}: one of {', '.join(FIRMWARE_TYPES)}")
    run = load_run(folder)
    out = Path(out_dir) if out_dir is not None else run.folder / "export"
    beliefs, photos, notes = _inputs(run, wanted, named)
    missions = uav_missions(run, photos, hold_s=hold_s, home_alt_amsl_m=home_alt_amsl_m)
    files: list[Path] = []
    if beliefs is not None:
        from missions.export.geotiff import write_belief, write_truth

        files.append(write_belief(run, beliefs, out / "belief.tif", north_up=north_up))
        files.append(write_truth(run, beliefs, out / "truth.tif", north_up=north_up))
    if photos and "geojson" in wanted:
        files.append(write_geojson(out / "paths.geojson", run, photos))
    for m in missions:
        if "plan" in wanted:
            files.append(write_plan(out / f"uav{m.uav}.plan", m, autopilot))
        if "waypoints" in wanted:
            files.append(write_waypoints(out / f"uav{m.uav}.waypoints", m))
    return ExportResult(out, tuple(files), tuple(notes))
