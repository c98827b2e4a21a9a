"""A UAV's mission as a Mission Planner ``.waypoints`` file (``QGC WPL 110``), and back.

The plain-text mission format of mavlink.io's "File Formats" page, which Mission
Planner, QGroundControl and MAVProxy read: the line ``QGC WPL 110``, then one line per
item of twelve tab-separated fields — index, current (1 for item 0), frame, command,
param 1 … 4, latitude, longitude, altitude, autocontinue. Item 0 is home, in
MAV_FRAME_GLOBAL (0, altitude above mean sea level), as ArduPilot stores it; the
mission's items follow from index 1. Numbers are Python's shortest round-trip form.
The format has no way to say "NaN" that every reader takes, so a NaN parameter (the
waypoints' yaw: the autopilot's own heading rule) is written 0, which ArduCopter reads
the same way (its waypoint yaw is set by ``WP_YAW_BEHAVIOR``).
"""

from __future__ import annotations

import math
from pathlib import Path

from missions import atomic
from missions.config import MissionError
from missions.export.geodesy import GeoPoint
from missions.export.mission_items import (
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL,
    MissionFile,
    PlanItem,
    UavMission,
)

__all__ = ["HEADER", "read_waypoints", "waypoints_text", "write_waypoints"]

HEADER = "QGC WPL 110"


def _fmt(v: float) -> str:
    return "0" if math.isnan(v) else repr(float(v))


def _line(index: int, item: PlanItem) -> str:
    fields = [str(index), "1" if index == 0 else "0", str(item.frame), str(item.command)]
    fields += [_fmt(v) for v in item.params]
    fields.append("1" if item.autocontinue else "0")
    return "\t".join(fields)


def waypoints_text(mission: UavMission) -> str:
    """The ``.waypoints`` text of ``mission``: home, then its items."""
    h = mission.home
    home = PlanItem.from_params(
        MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL, (0, 0, 0, 0, h.lat_deg, h.lon_deg, h.alt_amsl_m)
    )
    lines = [HEADER, _line(0, home)]
    lines += [_line(i, item) for i, item in enumerate(mission.items, start=1)]
    return "\n".join(lines) + "\n"


def write_waypoints(path: Path, mission: UavMission) -> Path:
    """Write the ``.waypoints`` of ``mission`` (whole or not at all)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic.write_text(path, waypoints_text(mission))
    return path


def _parse_line(path: Path, number: int, line: str, expected: int) -> PlanItem:
    fields = line.split("\t") if "\t" in line else line.split()
    if len(fields) != 12:
        raise MissionError(
            f"{path}, line {number}: {len(fields)} fields, expected 12 (index, current, "
            "frame, command, param1-4, lat, lon, alt, autocontinue)"
        )
    try:
        index, _, frame, command = (int(f) for f in fields[:4])
        values = [float(f) for f in fields[4:11]]
        autocontinue = int(fields[11])
    except ValueError:
        raise MissionError(f"{path}, line {number}: a field is not a number") from None
    if index != expected:
        raise MissionError(f"{path}, line {number}: index {index}, expected {expected}")
    return PlanItem.from_params(command, frame, values, autocontinue == 1)


def read_waypoints(path: str | Path) -> MissionFile:
    """Home (item 0) and the items of a ``QGC WPL 110`` file.

    Raises
    ------
    MissionError
        Not such a file, a line without its twelve fields, or indices out of order.
    """
    path = Path(path)
    try:
        lines = [ln.rstrip("\r") for ln in path.read_text(encoding="utf-8").split("\n")]
    except OSError as exc:
        raise MissionError(f"{path}: cannot read ({exc.strerror})") from None
    if not lines or lines[0].strip() != HEADER:
        raise MissionError(f"{path}: not a mission file (its first line must be {HEADER!r})")
    items: list[PlanItem] = []
    for n, ln in enumerate(lines[1:], start=2):
        if ln.strip():
            items.append(_parse_line(path, n, ln, len(items)))
    if not items:
        raise MissionError(f"{path}: no home item (line 2)")
    home = items[0]
    return MissionFile(GeoPoint(home.lat_deg, home.lon_deg, home.alt_m), tuple(items[1:]))
