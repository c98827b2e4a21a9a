"""The MAVLink mission protocol of the stub vehicle: missions, geofence and rally.

Upload: MISSION_COUNT → (MISSION_REQUEST_INT seq → MISSION_ITEM_INT)… → MISSION_ACK;
download: MISSION_REQUEST_LIST → MISSION_COUNT → (REQUEST → ITEM)… ← MISSION_ACK;
MISSION_CLEAR_ALL → MISSION_ACK. The ``mission_type`` field selects the list (0
mission, 1 geofence, 2 rally). MISSION_ITEM and MISSION_REQUEST (float variants) are
accepted too. A request the client did not answer is repeated (up to 30 times, every
``retry_s`` of wall time, 0.1 s plus the link's round trip: these are link timeouts,
not vehicle timers; repeating sooner than an answer can come would spend the client's
retries, MAVSDK's 5 sends an item, on answers still on their way); the completing
MISSION_ACK is repeated until the client starts another transfer (8 at most), and a
repeated last item after the upload completed gets it again.

Untyped (the legacy firmware, ArduCopter 3.5 ``GCS_MAVLINK::handle_mission_count`` and
``handle_mission_request``): ``mission_type`` is ignored and every message is about the
mission (list 0), including a MISSION_COUNT, MISSION_REQUEST_LIST or MISSION_CLEAR_ALL
of type FENCE or RALLY; everything sent carries ``mission_type`` 0. MISSION_COUNT
truncates the mission to its count at once, the items are asked for with the float
MISSION_REQUEST (40), and each item received replaces the mission's item of that
``seq`` as it comes (an interrupted upload leaves new items before old ones). A
MISSION_REQUEST is answered with the float MISSION_ITEM (39), MISSION_REQUEST_INT with
MISSION_ITEM_INT.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from mavlink_bridge.dialect import Message, mav

__all__ = ["AMSL_FRAMES", "GLOBAL_FRAMES", "RELATIVE_FRAMES", "MissionItem", "MissionProtocol"]

# Superseded frames (5, 6, 11) and their replacements (0, 3, 10) mean the same thing.
AMSL_FRAMES = (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT)
RELATIVE_FRAMES = (
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
)
GLOBAL_FRAMES = AMSL_FRAMES + RELATIVE_FRAMES
_RETRY_S = 0.1
_RETRIES = 30
# The ACK that completes an upload is sent this many times (the first at once, the rest
# every _RETRY_S until the client starts another transfer): MAVSDK does not resend its
# last item, so a lost ACK would leave it waiting until its retries run out.
_FINAL_ACKS = 8
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1


@dataclass(frozen=True)
class MissionItem:
    """One stored item, as MISSION_ITEM_INT carries it (``x``, ``y`` in degrees × 1e7
    for global frames)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = 0

    @classmethod
    def from_message(cls, msg: Message) -> MissionItem:
        """The item a MISSION_ITEM_INT or MISSION_ITEM carries.

        Raises
        ------
        ValueError, OverflowError
            A MISSION_ITEM position that no MISSION_ITEM_INT could carry (not finite,
            or beyond int32 once in 1e-7 degrees): the stub ignores the message.
        """
        x, y = msg.x, msg.y
        if msg.get_type() == "MISSION_ITEM" and msg.frame in GLOBAL_FRAMES:
            x, y = round(x * 1e7), round(y * 1e7)
        for name, v in (("x", x), ("y", y)):
            if not _INT32_MIN <= int(v) <= _INT32_MAX:
                raise ValueError(
                    f"MISSION_ITEM {name} {msg.x if name == 'x' else msg.y!r} out of range"
                )
        return cls(
            msg.seq,
            msg.frame,
            msg.command,
            msg.current,
            msg.autocontinue,
            msg.param1,
            msg.param2,
            msg.param3,
            msg.param4,
            int(x),
            int(y),
            msg.z,
            getattr(msg, "mission_type", 0),
        )


@dataclass
class _Upload:
    partner: tuple[int, int]
    mission_type: int
    count: int
    items: list[MissionItem]
    asked_at: float
    retries: int = 0


class MissionProtocol:
    """Mission lists and the transfer state machine of one vehicle.

    Parameters
    ----------
    encoder : pymavlink MAVLink object
        Builds the messages (``link.mav``).
    send : callable
        Sends a built message on every link.
    on_change : callable, optional
        Called with the mission type after a list changed (upload or clear).
    typed : bool
        False: ``mission_type`` is ignored, as ArduCopter 3.5 does (see above).
    retry_s : float
        Wall seconds after which an unanswered request is repeated (0.1 s plus the
        link's round trip).
    """

    def __init__(
        self,
        encoder: Any,
        send: Callable[[Message], None],
        on_change: Callable[[int], None] | None = None,
        typed: bool = True,
        retry_s: float = _RETRY_S,
    ) -> None:
        self._enc = encoder
        self._retry_s = retry_s
        self._send = send
        self._on_change = on_change
        self._typed = typed
        self.lists: dict[int, list[MissionItem]] = {0: [], 1: [], 2: []}
        self._upload: _Upload | None = None
        self._done: tuple[tuple[int, int], int, int] | None = None  # partner, type, count
        self._acks_left = 0
        self._acked_at = 0.0

    def handle(self, msg: Message) -> bool:
        """Handle a mission-protocol message; False when it is not one."""
        kind = msg.get_type()
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = getattr(msg, "mission_type", 0) if self._typed else 0
        if kind != "MISSION_ITEM_INT" and kind != "MISSION_ITEM":
            self._acks_left = 0  # the client moved on: it had the ACK
        if kind == "MISSION_COUNT":
            self._count(partner, mtype, msg.count)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            item = MissionItem.from_message(msg)
            self._item(item if self._typed else replace(item, mission_type=0), partner)
        elif kind == "MISSION_REQUEST_LIST":
            items = self.lists.get(mtype, [])
            self._send(self._enc.mission_count_encode(*partner, len(items), mtype))
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            as_float = kind == "MISSION_REQUEST" and not self._typed
            self._send_item(partner, mtype, msg.seq, as_float)
        elif kind == "MISSION_CLEAR_ALL":
            self._store(mtype, [], partner)
        elif kind == "MISSION_ACK":
            pass  # the end of a download: nothing to do
        else:
            return False
        return True

    def poll(self) -> None:
        """Repeat an unanswered item request (giving up after the retries), and the
        completing ACK of the last upload."""
        if self._acks_left and self._done and time.monotonic() - self._acked_at >= self._retry_s:
            partner, mtype, _ = self._done
            self._ack(partner, mav.MAV_MISSION_ACCEPTED, mtype)
            self._acks_left -= 1
            self._acked_at = time.monotonic()
        up = self._upload
        if up is None or time.monotonic() - up.asked_at < self._retry_s:
            return
        if up.retries >= _RETRIES:
            self._ack(up.partner, mav.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)
            self._upload = None
            return
        up.retries += 1
        self._request(up, len(up.items))

    def _count(self, partner: tuple[int, int], mtype: int, count: int) -> None:
        if mtype not in self.lists:
            self._ack(partner, mav.MAV_MISSION_UNSUPPORTED, mtype)
        elif count == 0:
            self._store(mtype, [], partner)
        else:
            if not self._typed:  # 3.5 truncates at once, then overwrites item by item
                self.lists[mtype] = self.lists[mtype][:count]
            self._upload = _Upload(partner, mtype, count, [], time.monotonic())
            self._request(self._upload, 0)

    def _send_item(
        self, partner: tuple[int, int], mtype: int, seq: int, as_float: bool = False
    ) -> None:
        items = self.lists.get(mtype, [])
        if not 0 <= seq < len(items):
            self._ack(partner, mav.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return
        it = items[seq]
        if as_float:
            self._send(_float_item(self._enc, partner, it))
            return
        self._send(
            self._enc.mission_item_int_encode(
                *partner,
                it.seq,
                it.frame,
                it.command,
                it.current,
                it.autocontinue,
                it.param1,
                it.param2,
                it.param3,
                it.param4,
                it.x,
                it.y,
                it.z,
                mtype,
            )
        )

    def _request(self, up: _Upload, seq: int) -> None:
        up.asked_at = time.monotonic()
        if self._typed:
            self._send(self._enc.mission_request_int_encode(*up.partner, seq, up.mission_type))
        else:
            self._send(self._enc.mission_request_encode(*up.partner, seq, up.mission_type))

    def _item(self, item: MissionItem, partner: tuple[int, int]) -> None:
        up = self._upload
        if up is None and self._done == (partner, item.mission_type, item.seq + 1):
            self._ack(partner, mav.MAV_MISSION_ACCEPTED, item.mission_type)  # ACK was lost
            return
        if up is None or partner != up.partner or item.mission_type != up.mission_type:
            return  # not part of an upload in progress (a late duplicate)
        if item.seq != len(up.items):
            self._request(up, len(up.items))  # out of order: ask again for the one we need
            return
        up.items.append(item)
        up.retries = 0
        if not self._typed:
            self._write_through(item)
        if len(up.items) < up.count:
            self._request(up, len(up.items))
        else:
            self._upload = None
            self._store(up.mission_type, up.items, partner)

    def _store(self, mtype: int, items: list[MissionItem], partner: tuple[int, int]) -> None:
        self.lists[mtype] = list(items)
        self._ack(partner, mav.MAV_MISSION_ACCEPTED, mtype)
        self._done = (partner, mtype, len(items))
        self._acks_left, self._acked_at = _FINAL_ACKS - 1, time.monotonic()
        if self._on_change is not None:
            self._on_change(mtype)

    def _write_through(self, item: MissionItem) -> None:
        """Replace (or append) the mission's item ``item.seq`` now, as 3.5 writes each
        item to storage when it arrives."""
        items = list(self.lists[0])  # a new list: readers may hold the old one
        if item.seq < len(items):
            items[item.seq] = item
        else:
            items.append(item)
        self.lists[0] = items

    def _ack(self, partner: tuple[int, int], result: int, mtype: int) -> None:
        self._send(self._enc.mission_ack_encode(*partner, result, mtype))


def _float_item(encoder: Any, partner: tuple[int, int], it: MissionItem) -> Message:
    """MISSION_ITEM (float) of a stored item: global ``x``, ``y`` back in degrees."""
    x, y = (it.x / 1e7, it.y / 1e7) if it.frame in GLOBAL_FRAMES else (it.x, it.y)
    return encoder.mission_item_encode(
        *partner, it.seq, it.frame, it.command, it.current, it.autocontinue,
        it.param1, it.param2, it.param3, it.param4, x, y, it.z, 0,
    )  # fmt: skip
