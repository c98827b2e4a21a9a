"""A UAV's mission as a QGroundControl ``.plan`` file (JSON), and back.

The format is the one QGroundControl writes and reads (``MissionController::
_loadJsonMissionFileV2``, ``MissionItem::load``, ``SimpleMissionItem::load``):

- top level: ``fileType`` "Plan", ``version`` 1, ``groundStation``, ``mission``,
  ``geoFence`` (version 2, empty ``circles`` and ``polygons``), ``rallyPoints``
  (version 2, empty ``points``);
- ``mission``: ``version`` 2, ``firmwareType`` (MAV_AUTOPILOT: 12 PX4, 3 ArduPilot;
  QGroundControl refuses to send a plan of another family to a vehicle),
  ``vehicleType`` (MAV_TYPE 2, quadrotor), ``cruiseSpeed``, ``hoverSpeed`` (m/s, for
  its time estimates only), ``globalPlanAltitudeMode`` 1 (relative to home),
  ``plannedHomePosition`` [lat, lon, alt AMSL], ``items``;
- each item: ``type`` "SimpleItem", ``command``, ``frame``, ``params`` (seven: NaN is
  written ``null``, as QGroundControl does), ``autoContinue``, ``doJumpId`` (1, 2, …);
  an item with a position adds ``AltitudeMode`` 1, ``Altitude`` (= param 7) and
  ``AMSLAltAboveTerrain`` null, which QGroundControl wants all three or none of.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from missions import atomic
from missions.config import MissionError
from missions.export.geodesy import GeoPoint
from missions.export.mission_items import (
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MissionFile,
    PlanItem,
    UavMission,
)

__all__ = ["FIRMWARE_TYPES", "plan_json", "read_plan", "write_plan"]

FIRMWARE_TYPES = {"px4": 12, "ardupilot": 3}
"""MAV_AUTOPILOT of each autopilot family (``mission.firmwareType``)."""
_MAV_TYPE_QUADROTOR = 2
_ALTITUDE_MODE_RELATIVE = 1  # QGroundControl's AltitudeFrame: 1 = relative to home
# QGroundControl's defaults (m/s): used only for its flight-time estimates.
_CRUISE_SPEED_M_S = 15.0
_HOVER_SPEED_M_S = 5.0


def _number(v: float) -> float | None:
    return None if math.isnan(v) else v


def _item_json(item: PlanItem, jump_id: int) -> dict[str, Any]:
    out: dict[str, Any] = {
        "type": "SimpleItem",
        "autoContinue": item.autocontinue,
        "command": item.command,
        "doJumpId": jump_id,
        "frame": item.frame,
        "params": [_number(v) for v in item.params],
    }
    if item.command != MAV_CMD_NAV_RETURN_TO_LAUNCH:
        out |= {
            "AltitudeMode": _ALTITUDE_MODE_RELATIVE,
            "Altitude": item.alt_m,
            "AMSLAltAboveTerrain": None,
        }
    return out


def plan_json(mission: UavMission, autopilot: str = "px4") -> dict[str, Any]:
    """The ``.plan`` of ``mission`` as a JSON object.

    Raises
    ------
    MissionError
        An autopilot family other than ``"px4"`` or ``"ardupilot"``.
    """
    if autopilot not in FIRMWARE_TYPES:
        raise MissionError(f"--autopilot {autopilot!r}: one of {', '.join(FIRMWARE_TYPES)}")
    h = mission.home
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {
            "version": 2,
            "firmwareType": FIRMWARE_TYPES[autopilot],
            "vehicleType": _MAV_TYPE_QUADROTOR,
            "cruiseSpeed": _CRUISE_SPEED_M_S,
            "hoverSpeed": _HOVER_SPEED_M_S,
            "globalPlanAltitudeMode": _ALTITUDE_MODE_RELATIVE,
            "plannedHomePosition": [h.lat_deg, h.lon_deg, h.alt_amsl_m],
            "items": [_item_json(it, i) for i, it in enumerate(mission.items, start=1)],
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }


def write_plan(path: Path, mission: UavMission, autopilot: str = "px4") -> Path:
    """Write the ``.plan`` of ``mission`` (whole or not at all)."""
    text = json.dumps(plan_json(mission, autopilot), indent=4, allow_nan=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic.write_text(path, text + "\n")
    return path


def _param(path: Path, where: str, v: Any) -> float:
    if v is None:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise MissionError(f"{path}: {where} = {v!r} is not a number or null")
    return float(v)


def _item(path: Path, i: int, obj: Any) -> PlanItem:
    where = f"mission.items[{i}]"
    if not isinstance(obj, dict) or obj.get("type") != "SimpleItem":
        raise MissionError(f"{path}: {where} is not a SimpleItem (complex items are not read)")
    params = obj.get("params")
    if not isinstance(params, list) or len(params) != 7:
        raise MissionError(f"{path}: {where}.params must be a list of 7 numbers")
    p = [_param(path, f"{where}.params[{k}]", v) for k, v in enumerate(params)]
    for key in ("command", "frame"):
        if not isinstance(obj.get(key), int):
            raise MissionError(f"{path}: {where}.{key} must be an integer")
    return PlanItem.from_params(obj["command"], obj["frame"], p, bool(obj.get("autoContinue")))


def read_plan(path: str | Path) -> MissionFile:
    """The planned home and the items of a ``.plan`` of simple items.

    Raises
    ------
    MissionError
        Not JSON, not a Plan of version 1 with a mission of version 2, or an item that
        is not a SimpleItem of seven params.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise MissionError(f"{path}: cannot read ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise MissionError(f"{path}: not JSON ({exc})") from None
    if not isinstance(data, dict) or data.get("fileType") != "Plan" or data.get("version") != 1:
        raise MissionError(f"{path}: not a QGroundControl plan (fileType 'Plan', version 1)")
    mission = data.get("mission")
    if not isinstance(mission, dict) or mission.get("version") != 2:
        raise MissionError(f"{path}: mission must be an object of version 2")
    home = mission.get("plannedHomePosition")
    if not isinstance(home, list) or len(home) != 3:
        raise MissionError(f"{path}: mission.plannedHomePosition must be [lat, lon, alt]")
    h = [_param(path, f"mission.plannedHomePosition[{k}]", v) for k, v in enumerate(home)]
    items = mission.get("items")
    if not isinstance(items, list):
        raise MissionError(f"{path}: mission.items must be a list")
    return MissionFile(GeoPoint(*h), tuple(_item(path, i, it) for i, it in enumerate(items)))
