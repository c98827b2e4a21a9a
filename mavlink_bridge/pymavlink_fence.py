"""Geofence upload over pymavlink: the mission protocol with ``mission_type`` FENCE.

The upload (docs/mavlink.md): MISSION_COUNT, then the vehicle asks for each item
(MISSION_REQUEST_INT, or MISSION_REQUEST from older firmware) and gets a
MISSION_ITEM_INT, until it answers with MISSION_ACK. Each item is a
MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION vertex with the polygon's vertex count as
``param1``. The last message is re-sent when no answer comes within 0.5 s, up to five
times in a row, as MAVSDK does.

Firmware that ignores ``mission_type`` (ArduPilot before 4.0) answers the count with
requests for an ordinary mission. Such a request alone could be another ground
station's upload; when it came and no fence answer follows within the answer timeout,
the upload is cancelled (a MISSION_ACK of MAV_MISSION_OPERATION_CANCELLED) before a
fence vertex can land in the vehicle's mission, and fails with a reason that says so
(:mod:`mavlink_bridge.legacy_fence` is that firmware's protocol).
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable

from mavlink_bridge.dialect import Message, mav
from mavlink_bridge.errors import MissionUploadError
from mavlink_bridge.link import Link
from mavlink_bridge.tasks import wait_for

__all__ = ["FENCE_MESSAGES", "FenceUpload"]

FENCE_MESSAGES = ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")
"""What the vehicle answers during an upload (those of mission_type FENCE are ours)."""
_ANSWER_TIMEOUT_S = 0.5
_RESENDS = 5


class FenceUpload:
    """Uploads of one vehicle's geofence.

    Parameters
    ----------
    link : Link
    url : str
        Named in the errors.
    system_id : callable
        The vehicle's system id.
    check_link : callable
        Raises if the link is lost (a silent vehicle says so rather than "no answer").
    """

    def __init__(
        self,
        link: Link,
        url: str,
        *,
        system_id: Callable[[], int],
        check_link: Callable[[], None],
    ) -> None:
        self._link, self._url = link, url
        self._system_id = system_id
        self._check_link = check_link
        self._inbox: asyncio.Queue[Message] = asyncio.Queue()
        self._uploading = False
        self._ordinary_requests = 0

    def on_message(self, msg: Message) -> None:
        """One of :data:`FENCE_MESSAGES` from the vehicle: those of mission_type FENCE
        are the upload's answers; during an upload, a request for an ordinary mission
        item is remembered (the firmware may have ignored the type)."""
        kind = getattr(msg, "mission_type", 0)
        if kind == mav.MAV_MISSION_TYPE_FENCE:
            self._inbox.put_nowait(msg)
        elif self._uploading and msg.get_type() != "MISSION_ACK":
            self._ordinary_requests += 1

    def _items(self, vertices_deg: list[tuple[float, float]]) -> list[Message]:
        encode, system = self._link.mav.mission_item_int_encode, self._system_id()
        vertex, frame = mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mav.MAV_FRAME_GLOBAL
        count = len(vertices_deg)
        items = []
        for seq, (lat, lon) in enumerate(vertices_deg):
            # current 0, autocontinue 1, param1 the polygon's vertex count
            items.append(encode(system, mav.MAV_COMP_ID_AUTOPILOT1, seq, frame, vertex, 0, 1, count,
                                0, 0, 0, round(lat * 1e7), round(lon * 1e7), 0.0,
                                mav.MAV_MISSION_TYPE_FENCE))  # fmt: skip
        return items

    async def upload(self, vertices_deg: list[tuple[float, float]]) -> None:
        """Replace the fence with one inclusion polygon of ``(lat_deg, lon_deg)``.

        Raises
        ------
        MissionUploadError
            Refused (the MAV_MISSION_RESULT), an item asked for that does not exist, or
            no answer.
        LinkLost
        """
        items = self._items(vertices_deg)
        while not self._inbox.empty():
            self._inbox.get_nowait()  # answers to an earlier upload
        last = self._link.mav.mission_count_encode(
            self._system_id(), mav.MAV_COMP_ID_AUTOPILOT1, len(items), mav.MAV_MISSION_TYPE_FENCE
        )
        self._uploading, self._ordinary_requests = True, 0
        try:
            while True:
                msg = await self._answer_to(last)
                if msg.get_type() == "MISSION_ACK":
                    self._check_ack(msg)
                    return
                if not 0 <= msg.seq < len(items):
                    raise MissionUploadError(self._url, "geofence", f"asked for item {msg.seq}")
                last = items[msg.seq]
        finally:
            self._uploading = False

    def _cancel(self, mission_type: int) -> None:
        encode = self._link.mav.mission_ack_encode
        self._link.mav.send(
            encode(self._system_id(), mav.MAV_COMP_ID_AUTOPILOT1,
                   mav.MAV_MISSION_OPERATION_CANCELLED, mission_type)
        )  # fmt: skip

    async def _answer_to(self, msg: Message) -> Message:
        """Send ``msg`` until the vehicle answers."""
        for _ in range(_RESENDS + 1):
            self._link.mav.send(msg)
            try:
                return await wait_for(self._inbox.get(), _ANSWER_TIMEOUT_S)
            except TimeoutError:
                if self._ordinary_requests:
                    self._cancel(mav.MAV_MISSION_TYPE_MISSION)
                    raise MissionUploadError(
                        self._url,
                        "geofence",
                        "the vehicle answered with requests for ordinary mission items: its "
                        "firmware ignores mission_type and has no mission-protocol fence "
                        "(upload cancelled)",
                    ) from None
                continue
        self._check_link()
        raise MissionUploadError(self._url, "geofence", "no answer")

    def _check_ack(self, ack: Message) -> None:
        if ack.type != mav.MAV_MISSION_ACCEPTED:
            entry = mav.enums["MAV_MISSION_RESULT"].get(ack.type)
            raise MissionUploadError(self._url, "geofence", entry.name if entry else str(ack.type))
