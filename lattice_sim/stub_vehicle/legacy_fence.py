"""The geofence of the legacy firmware: ``FENCE_TOTAL`` and FENCE_POINT messages.

ArduPilot before 4.0 (and MAVProxy's ``fence`` module, which speaks it) keeps a polygon
fence as numbered points: ``FENCE_TOTAL`` says how many; FENCE_POINT (160:
``target_system``, ``target_component``, ``idx``, ``count``, ``lat``, ``lng`` in float
degrees) stores point ``idx``; FENCE_FETCH_POINT (161, ``idx``) answers with the stored
point as FENCE_POINT (``count`` = ``FENCE_TOTAL``). Point 0 is the return point,
points 1..count-2 the polygon's vertices, point count-1 closes it (equal to point 1).

Followed: ArduCopter 3.5's ``AC_Fence::handle_msg`` and ``load_polygon_from_eeprom``
for storage, conversion and validity (``AC_PolyFence_loader::boundary_valid``: at least
5 points, the closing point equal to point 1, the return point inside); the acceptance
checks and their STATUSTEXTs of 4.0's compatibility layer
(``AC_PolyFence_loader::handle_msg_fence_point``): a point is stored only when
``count`` equals ``FENCE_TOTAL`` and ``idx < count`` (3.5 itself stored any index, so a
ground station that passes these checks works on both); MAVProxy's ``mavproxy_fence``
for the client's order (FENCE_ACTION 0, FENCE_TOTAL, then each point sent and read
back, FENCE_ACTION restored). Points are kept like 3.5's EEPROM: by index, surviving a
change of ``FENCE_TOTAL``, 0, 0 where never written.

A complete, valid polygon is enforced exactly as the mission-protocol fence is
(:mod:`.fence`, the geofence failsafe of :mod:`.failsafes`: return to launch), while
``FENCE_ENABLE`` is not 0, ``FENCE_TYPE`` has its polygon bit and ``FENCE_ACTION`` is
not 0 (report only). The stub has no altitude or circle fence.
"""

from __future__ import annotations

from collections.abc import MutableMapping

import numpy as np

from lattice_sim.stub_vehicle.autopilot import Autopilot, Outbox
from lattice_sim.stub_vehicle.fence import inside_polygon
from lattice_sim.stub_vehicle.firmware import (
    FENCE_ACTION,
    FENCE_ENABLE,
    FENCE_TOTAL,
    FENCE_TYPE,
    FENCE_TYPE_POLYGON,
)
from lattice_sim.stub_vehicle.missions import MissionItem
from mavlink_bridge.dialect import Message, mav

__all__ = ["MIN_POINTS", "LegacyFence", "polygon_vertices"]

MIN_POINTS = 5  # return point, a triangle, the closing point
_FENCE_LIST = mav.MAV_MISSION_TYPE_FENCE
_WARNING = mav.MAV_SEVERITY_WARNING


def _to_e7(deg: float) -> int:
    # (int32_t)(packet.lat * 1.0e7f): a float32 product, truncated toward zero.
    return int(np.float32(deg) * np.float32(1e7))


def _to_deg(e7: int) -> float:
    return float(np.float32(e7) * np.float32(1e-7))  # point.x * 1.0e-7f


def polygon_vertices(points: list[tuple[int, int]]) -> list[tuple[int, int]] | None:
    """The polygon of a point list (latitude, longitude × 1e7), or None when it is no
    valid fence (too few points, not closed, or the return point outside)."""
    if len(points) < MIN_POINTS or points[1] != points[-1]:
        return None
    vertices = points[1:-1]
    ring = [np.array(v, float) for v in vertices]
    if not inside_polygon(np.array(points[0], float), ring):
        return None
    return vertices


def _vertex_item(seq: int, lat_e7: int, lon_e7: int) -> MissionItem:
    return MissionItem(
        seq, mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 0, 1,
        0.0, 0.0, 0.0, 0.0, lat_e7, lon_e7, 0.0, _FENCE_LIST,
    )  # fmt: skip


class LegacyFence:
    """The FENCE_POINT store of one legacy vehicle.

    Parameters
    ----------
    autopilot : Autopilot
        Holds the ``FENCE_*`` parameters; says the refusals.
    send : callable
        Sends the FENCE_POINT answers.
    lists : mutable mapping of int to list of MissionItem
        The lists the autopilot's fence check reads: the enforced polygon goes to list 1
        (the mission protocol of the legacy firmware never writes it).
    """

    def __init__(
        self, autopilot: Autopilot, send: Outbox, lists: MutableMapping[int, list[MissionItem]]
    ) -> None:
        self._autopilot = autopilot
        self._send = send
        self._lists = lists
        self.stored: dict[int, tuple[int, int]] = {}  # idx → latitude, longitude × 1e7
        self._version = 0
        self._published: tuple[object, ...] | None = None

    @property
    def total(self) -> int:
        """``FENCE_TOTAL`` as a point count."""
        value = self._autopilot.params[FENCE_TOTAL]
        return max(0, min(int(value + 0.01), 255)) if np.isfinite(value) else 0

    def points(self) -> list[tuple[int, int]]:
        """Points 0..FENCE_TOTAL-1 as stored (0, 0 where never written)."""
        return [self.stored.get(i, (0, 0)) for i in range(self.total)]

    def store(self, msg: Message) -> None:
        """FENCE_POINT: store the point, or say why not."""
        total = self.total
        if msg.count != total:
            self._warn(f"Invalid fence point, bad count ({msg.count} vs {total})")
        elif msg.idx >= total:
            self._warn(f"Invalid fence point, index past total ({msg.idx} >= {total})")
        elif not (-90 <= msg.lat <= 90 and -180 <= msg.lng <= 180):
            self._warn("Invalid fence point, bad lat or lng")
        else:
            self.stored[msg.idx] = (_to_e7(msg.lat), _to_e7(msg.lng))
            self._version += 1
            self.poll()

    def fetch(self, msg: Message) -> None:
        """FENCE_FETCH_POINT: answer with the stored point, or say why not."""
        total = self.total
        if msg.idx >= total:
            self._warn(f"Invalid fence point, index past total({msg.idx} >= {total})")
            return
        lat_e7, lon_e7 = self.stored.get(msg.idx, (0, 0))
        self._send(
            mav.MAVLink_fence_point_message(
                msg.get_srcSystem(), msg.get_srcComponent(), msg.idx, total,
                _to_deg(lat_e7), _to_deg(lon_e7),
            )
        )  # fmt: skip

    def poll(self) -> None:
        """Publish the polygon to enforce (none when invalid or switched off) after the
        points or a ``FENCE_*`` parameter changed."""
        p = self._autopilot.params
        key = (self._version, self.total, p[FENCE_ENABLE], p[FENCE_TYPE], p[FENCE_ACTION])
        if key == self._published:
            return
        self._published = key
        vertices = polygon_vertices(self.points()) if self._enforced() else None
        self._lists[_FENCE_LIST] = [
            _vertex_item(i, lat, lon) for i, (lat, lon) in enumerate(vertices or [])
        ]

    def _enforced(self) -> bool:
        p = self._autopilot.params
        polygon_on = int(p[FENCE_TYPE]) & FENCE_TYPE_POLYGON
        return bool(p[FENCE_ENABLE]) and bool(polygon_on) and bool(p[FENCE_ACTION])

    def _warn(self, text: str) -> None:
        self._autopilot.say(text, _WARNING)
