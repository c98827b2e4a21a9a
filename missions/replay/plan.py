"""What a replay replays: the mission, and the pose of every photo it will ask for.

Two sources. A **run folder** of ``uavsense fly`` is replayed from its
``config.resolved.toml`` and the photo markers of every UAV's ``.tlog``: each photo
request (step, UAV) is answered with the exact pose that UAV's camera used, so the
beliefs come out bit for bit as they were in flight — fusion included — unless
``--set`` changes the mapping or fusion, which is the point of re-processing.

Any other **log** is one UAV's flight: its photos are found by a rule
(:mod:`missions.replay.photos`), photo *k* answers step *k*, and the field frame is the
one the mission (or ``--set field.origin_*``) gives, the log's home for what they do
not give; ``replay.json`` says which. Photos from less than a metre above the field's
ground (before take-off, after landing) are left out and counted.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from autonomy.lattice import Lattice, Pose
from autonomy.team import PhotoRequest
from mavlink_bridge.errors import LogError
from mavlink_bridge.frames import Anchor
from mavlink_bridge.logs.records import VehicleSample
from missions.config import (
    MissionConfig,
    MissionError,
    Override,
    apply_overrides,
    parse_mission,
    parse_override,
    read_mission_file,
)
from missions.replay.photos import MIN_ALT_M, LoggedPhoto, ObserveRule
from missions.replay.scan import AUTO_RULES, LogScan, scan_log

__all__ = ["FieldPose", "ReplayPlan", "plan_replay"]

FieldPose = tuple[float, float, float]
_ORIGIN_KEYS = ("origin_lat_deg", "origin_lon_deg", "origin_alt_amsl_m")


@dataclass
class ReplayPlan:
    """A replay's mission, and the logged photo of each (step, UAV).

    Attributes
    ----------
    config : MissionConfig
        The mission as replayed (``mission.steps`` from the log).
    poses : dict
        ``(step, uav)`` → ``((north_m, east_m, up_m), lattice pose or None)``: where
        the photo was taken in the field frame, and the lattice pose the flight was at
        (None: the nearest to the photo's).
    info : dict
        What ``replay.json`` says about the source.
    """

    config: MissionConfig
    poses: dict[tuple[int, int], tuple[FieldPose, Pose | None]]
    info: dict[str, Any]

    def photo(self, request: PhotoRequest, lattice: Lattice) -> tuple[FieldPose, Pose] | None:
        """The logged photo that answers ``request`` (None: the log has none)."""
        found = self.poses.get((request.step, request.uav))
        if found is None:
            return None
        pose, at = found
        return pose, at if at is not None else lattice.nearest_pose(*pose)


def _sample_pose(s: VehicleSample, anchor: Anchor, origin: Anchor | None) -> FieldPose | None:
    """A sample's position in the field frame (None without one)."""
    if s.has_global and math.isfinite(s.alt_amsl_m):
        return anchor.to_local(s.lat_deg, s.lon_deg, s.alt_amsl_m)
    if s.local_ned_m is None:
        return None
    n, e, d = s.local_ned_m
    if origin is None:
        return n, e, -d  # no geodetic reference at all: the vehicle's own frame
    return anchor.to_local(*origin.to_geodetic(n, e, -d))


def _photo_pose(p: LoggedPhoto, anchor: Anchor, origin: Anchor | None) -> FieldPose | None:
    if p.marker is not None:
        return p.marker.north_m, p.marker.east_m, p.marker.up_m
    t = p.trigger
    if t is not None and math.isfinite(t.lat_deg) and math.isfinite(t.alt_amsl_m):
        return anchor.to_local(t.lat_deg, t.lon_deg, t.alt_amsl_m)
    return None if p.sample is None else _sample_pose(p.sample, anchor, origin)


def _anchor_of(cfg: MissionConfig) -> Anchor:
    f = cfg.field
    return Anchor(f.origin_lat_deg, f.origin_lon_deg, f.origin_alt_amsl_m)


def _anchor_json(a: Anchor, source: str) -> dict[str, Any]:
    return {"from": source, "lat_deg": a.lat_deg, "lon_deg": a.lon_deg,
            "alt_amsl_m": a.alt_amsl_m}  # fmt: skip


def _set(data: dict[str, Any], items: Sequence[Override]) -> dict[str, Any]:
    return apply_overrides(data, items)


# What a run folder's flight fixed: its poses, its UAVs, its field frame.
_FLOWN_KEYS = ("lattice.", "field.size_m", "field.origin_", "team.uavs")


def _refuse_flown(folder: Path, overrides: Sequence[Override]) -> None:
    for name, _ in overrides:
        if name.startswith(_FLOWN_KEYS):
            raise MissionError(
                f"--set {name}: the flight of {folder} fixed it (its poses, UAVs and field "
                "frame are the logged ones); a replay re-processes the same photos: change "
                "the mapping, fusion, sensor or terrain keys"
            )


def _marker_poses(scans: list[LogScan]) -> dict[tuple[int, int], tuple[FieldPose, Pose | None]]:
    poses: dict[tuple[int, int], tuple[FieldPose, Pose | None]] = {}
    for scan in scans:
        for m in (p.marker for p in scan.photos["markers"]):
            if m is not None:
                lattice = None if m.lattice is None else Pose(*m.lattice)
                poses[(m.step, m.uav)] = ((m.north_m, m.east_m, m.up_m), lattice)
    return poses


def _plan_run_folder(
    folder: Path, overrides: Sequence[Override], stop: Callable[[], bool] | None
) -> ReplayPlan:
    resolved = folder / "config.resolved.toml"
    logs = sorted(folder.glob("flight_*.tlog"))
    if not resolved.is_file() or not logs:
        raise MissionError(
            f"{folder}: not a run folder of uavsense fly (it needs config.resolved.toml "
            "and flight_<uav>.tlog files); give a log file to replay any other flight"
        )
    _refuse_flown(folder, overrides)
    rule = ObserveRule("markers")
    scans = [scan_log(p, rules=(rule,), stop=stop) for p in logs]
    poses = _marker_poses(scans)
    data = _set(read_mission_file(resolved), overrides)
    cfg = parse_mission(data, base=folder.resolve())
    first = [u for u in range(cfg.team.uavs) if (0, u) not in poses]
    if first:
        raise MissionError(
            f"{folder}: its .tlogs hold no photo marker of UAV {first[0]} at step 0 (no "
            "marker at all: flown before markers; a log cut short: nothing to replay)"
        )
    cfg = parse_mission(_set(data, [("mission.steps", max(s for s, _ in poses))]), base=folder)
    info = {
        "source": str(folder),
        "kind": "run folder",
        "rule": rule.describe(),
        "photos": len(poses),
        "anchor": _anchor_json(_anchor_of(cfg), "mission"),
        "logs": [s.to_json(rule, len(s.photos["markers"])) for s in scans],
    }
    return ReplayPlan(cfg, poses, info)


def _choose(scan: LogScan, rule: ObserveRule | None) -> tuple[ObserveRule, list[LoggedPhoto]]:
    if rule is not None:
        return rule, scan.photos[rule.kind]
    for auto in AUTO_RULES:
        if scan.photos.get(auto.kind):
            return auto, scan.photos[auto.kind]
    return AUTO_RULES[-1], []


def _log_mission(
    scan: LogScan, mission: Path | None, overrides: Sequence[Override]
) -> tuple[dict[str, Any], Path, str]:
    """The mission tables for a log, and where its field frame comes from: the origin
    keys the mission file or ``--set`` give, the log's home for the others."""
    if mission is not None:
        data, base = read_mission_file(mission), mission.resolve().parent
    else:
        data, base = {"mission": {"name": scan.path.stem}}, Path.cwd()
    data = _set(data, overrides)
    field = data.get("field", {})
    given = [k for k in _ORIGIN_KEYS if isinstance(field, dict) and k in field]
    log_anchor = scan.anchor()
    if len(given) == len(_ORIGIN_KEYS):
        return data, base, "mission"
    if log_anchor is None:
        return data, base, "mission" if scan.first_global else "the vehicle's local frame"
    values = dict(zip(_ORIGIN_KEYS, (log_anchor.lat_deg, log_anchor.lon_deg,
                                     log_anchor.alt_amsl_m), strict=True))  # fmt: skip
    data = _set(data, [(f"field.{k}", v) for k, v in values.items() if k not in given])
    source = "log home" + (f" ({', '.join(given)} as given)" if given else "")
    return data, base, source


def _markers_mission(log: Path) -> Path:
    """The mission a marked log flew: its poses are in that mission's field frame."""
    resolved = log.parent / "config.resolved.toml"
    if not resolved.is_file():
        raise MissionError(
            f"{log}: its photo markers are poses in the field frame of the mission that flew "
            "them: give that mission (--mission, its config.resolved.toml), or replay the "
            "whole run folder"
        )
    return resolved


def _plan_log(
    path: Path,
    mission: Path | None,
    overrides: Sequence[Override],
    rule: ObserveRule | None,
    system: int | None,
    stop: Callable[[], bool] | None,
) -> ReplayPlan:
    scan = scan_log(path, system=system, rules=AUTO_RULES if rule is None else (rule,),
                    stop=stop)  # fmt: skip
    rule, photos = _choose(scan, rule)
    if rule.kind == "markers" and mission is None:
        mission = _markers_mission(path)
    data, base, anchor_from = _log_mission(scan, mission, overrides)
    anchor = _anchor_of(parse_mission(data, base=base))
    origin = scan.origin_anchor()
    poses: dict[tuple[int, int], tuple[FieldPose, Pose | None]] = {}
    low = 0
    for p in photos:
        pose = _photo_pose(p, anchor, origin)
        if pose is None:
            continue
        if pose[2] < MIN_ALT_M and p.marker is None:
            low += 1  # on the ground: the camera would see its own shadow
            continue
        m = p.marker
        at = Pose(*m.lattice) if m is not None and m.lattice is not None else None
        poses[(len(poses), 0)] = (pose, at)
    if not poses:
        counts = ", ".join(f"{k}: {len(v)}" for k, v in scan.photos.items())
        raise LogError(path, f"no photo found by the {rule.describe()} rule ({counts}"
                       f"{f'; {low} from the ground left out' if low else ''}); "
                       "choose another with --observe")  # fmt: skip
    cfg = parse_mission(_set(data, [("mission.steps", len(poses) - 1)]), base=base)
    if cfg.team.uavs != 1:
        raise MissionError(f"team.uavs = {cfg.team.uavs}: a log replays one UAV (give a "
                           "run folder of uavsense fly to replay a team)")  # fmt: skip
    info = {
        "source": str(path),
        "kind": "log",
        "rule": rule.describe(),
        "photos": len(poses),
        "photos_below_1m_left_out": low,
        "anchor": _anchor_json(anchor, anchor_from),
        "logs": [scan.to_json(rule, len(photos))],
    }
    return ReplayPlan(cfg, poses, info)


def plan_replay(
    source: str | Path,
    *,
    mission: str | Path | None = None,
    overrides: Sequence[Override | str] = (),
    observe: ObserveRule | None = None,
    system: int | None = None,
    stop: Callable[[], bool] | None = None,
) -> ReplayPlan:
    """What replaying ``source`` (a ``fly`` run folder, or a log file) replays.

    Parameters
    ----------
    source : str or Path
        A run folder of ``uavsense fly``, or a ``.tlog``, ``.ulg`` or ``.bin``.
    mission : str or Path, optional
        A mission file for a log (its field, terrain, sensor, mapping...).
    overrides : sequence
        ``--set`` overrides, applied to the mission.
    observe : ObserveRule, optional
        How to find a log's photos (default: markers, else camera triggers, else
        hovers).
    system : int, optional
        Which vehicle of a ``.tlog`` of several.
    stop : callable, optional
        Asked while the logs are read: True ends the planning (KeyboardInterrupt).

    Raises
    ------
    MissionError, LogError
        Before anything is written.
    """
    src = Path(source)
    sets = [parse_override(o) if isinstance(o, str) else o for o in overrides]
    if not src.exists():
        raise MissionError(f"{src}: no such log file or run folder")
    if src.is_dir():
        if mission is not None or observe not in (None, ObserveRule("markers")):
            raise MissionError(
                f"{src}: a run folder replays its own mission by its photo markers "
                "(drop --mission and --observe, or give one of its .tlogs)"
            )
        return _plan_run_folder(src, sets, stop)
    mission_path = None if mission is None else Path(mission)
    return _plan_log(src, mission_path, sets, observe, system, stop)
