"""The geofence of ArduPilot before 4.0: FENCE_POINT messages and ``FENCE_TOTAL``.

Firmware without MAV_PROTOCOL_CAPABILITY_MISSION_FENCE keeps its polygon in
parameters and points (docs/mavlink.md), as MAVProxy's ``fence`` module loads it:
``FENCE_TOTAL`` is set to the number of points; point 0 is the return point (here the
polygon's centroid), points 1..n the vertices and point n+1 closes the polygon (the
first vertex again). Each point is sent as FENCE_POINT and read back with
FENCE_FETCH_POINT. While the points are written ``FENCE_ACTION`` is 0, so a
half-written polygon cannot trigger a breach, and restored after.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable

from mavlink_bridge.dialect import Message, mav
from mavlink_bridge.errors import MissionUploadError
from mavlink_bridge.link import Link
from mavlink_bridge.params import ParamError, Params
from mavlink_bridge.tasks import ask

__all__ = ["LegacyFence", "legacy_points"]

_ANSWER_TIMEOUT_S = 0.5
_RETRIES = 3
_MATCH_DEG = 1e-5  # FENCE_POINT carries float32 degrees: ~1e-6° at these latitudes


def legacy_points(vertices_deg: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Return point, vertices, closing point: the ``FENCE_TOTAL`` points in order."""
    n = len(vertices_deg)
    centre = (sum(v[0] for v in vertices_deg) / n, sum(v[1] for v in vertices_deg) / n)
    return [centre, *vertices_deg, vertices_deg[0]]


class LegacyFence:
    """Legacy fence uploads of one vehicle.

    Parameters
    ----------
    link : Link
    url : str
    params : Params
    system_id : callable
    check_link : callable
    """

    def __init__(
        self,
        link: Link,
        url: str,
        params: Params,
        *,
        system_id: Callable[[], int],
        check_link: Callable[[], None],
    ) -> None:
        self._link, self._url, self._params = link, url, params
        self._system_id, self._check_link = system_id, check_link
        self._points: dict[int, asyncio.Future[tuple[float, float]]] = {}

    def on_message(self, msg: Message) -> None:
        """A FENCE_POINT from the vehicle: the answer to a FENCE_FETCH_POINT."""
        fut = self._points.get(msg.idx)
        if fut is not None and not fut.done():
            fut.set_result((float(msg.lat), float(msg.lng)))

    async def upload(self, vertices_deg: list[tuple[float, float]]) -> None:
        """Replace the fence with one inclusion polygon of ``(lat_deg, lon_deg)``.

        Raises
        ------
        MissionUploadError
            No fence parameters, a point not stored as sent, or no answer.
        LinkLost
        """
        points = legacy_points(vertices_deg)
        try:
            action = await self._params.get("FENCE_ACTION")
            await self._params.set("FENCE_ACTION", 0)
            try:
                await self._params.set("FENCE_TOTAL", len(points))
                for idx, point in enumerate(points):
                    await self._store(idx, len(points), point)
            finally:
                await self._params.set("FENCE_ACTION", action)
        except ParamError as exc:
            raise MissionUploadError(self._url, "legacy geofence", str(exc)) from None

    async def _store(self, idx: int, count: int, point: tuple[float, float]) -> None:
        system, comp = self._system_id(), mav.MAV_COMP_ID_AUTOPILOT1
        self._link.mav.fence_point_send(system, comp, idx, count, point[0], point[1])
        stored = await self.fetch(idx)
        if max(abs(stored[0] - point[0]), abs(stored[1] - point[1])) > _MATCH_DEG:
            raise MissionUploadError(
                self._url,
                "legacy geofence",
                f"point {idx} stored as {stored[0]:.7f}, {stored[1]:.7f}, sent "
                f"{point[0]:.7f}, {point[1]:.7f}",
            )

    async def fetch(self, idx: int) -> tuple[float, float]:
        """Point ``idx`` as the vehicle holds it.

        Raises
        ------
        MissionUploadError
            No answer.
        LinkLost
        """
        system, comp = self._system_id(), mav.MAV_COMP_ID_AUTOPILOT1
        point = await ask(
            lambda _: self._link.mav.fence_fetch_point_send(system, comp, idx),
            self._points,
            idx,
            timeout_s=_ANSWER_TIMEOUT_S,
            tries=_RETRIES + 1,
        )
        if point is not None:
            return point
        self._check_link()
        raise MissionUploadError(self._url, "legacy geofence", f"no FENCE_POINT {idx} read back")
