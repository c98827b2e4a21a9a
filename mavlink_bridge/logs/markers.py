"""Photo markers: how ``uavsense fly`` notes in a ``.tlog`` each photo it took.

A marker is a STATUSTEXT from our own ground-station side, written into the ``.tlog``
only (never sent to the vehicle), so that a replay of the log finds every photo with
the exact pose the camera used. Its text is ``uavsense photo`` followed by
``key=value`` pairs, the pose in ``float.hex`` (exact, not rounded); it is longer than
one STATUSTEXT's 50 characters, so it goes as MAVLink 2 chunks of one ``id``
(``chunk_seq`` 0, 1, …), the way long STATUSTEXTs are split (docs/mavlink.md).
"""

from __future__ import annotations

from mavlink_bridge.dialect import Message, mav
from mavlink_bridge.logs.records import PhotoMarker

__all__ = ["MARKER_PREFIX", "MarkerReader", "encode_marker"]

MARKER_PREFIX = "uavsense photo "
_CHUNK = 50


def _text(marker: PhotoMarker) -> str:
    fields = [
        f"step={marker.step}",
        f"uav={marker.uav}",
        f"photo={marker.photo}",
        f"n={marker.north_m.hex()}",
        f"e={marker.east_m.hex()}",
        f"u={marker.up_m.hex()}",
    ]
    if marker.lattice is not None:
        fields.append("pose={}/{}/{}".format(*marker.lattice))
    return MARKER_PREFIX + " ".join(fields)


def encode_marker(encoder: mav.MAVLink, marker: PhotoMarker, text_id: int) -> list[bytes]:
    """The packets of one marker (STATUSTEXT chunks of ``text_id``, 1–65535)."""
    text = _text(marker)
    chunks = [text[i : i + _CHUNK] for i in range(0, len(text), _CHUNK)]
    if len(text) % _CHUNK == 0:
        chunks.append("")  # a short (here empty) chunk ends the text, as receivers expect
    packets = []
    for seq, chunk in enumerate(chunks):
        msg = encoder.statustext_encode(mav.MAV_SEVERITY_DEBUG, chunk.encode(), text_id, seq)
        packets.append(msg.pack(encoder))
    return packets


def _decode(text: str, time_s: float) -> PhotoMarker | None:
    if not text.startswith(MARKER_PREFIX):
        return None
    try:
        kv = dict(item.split("=", 1) for item in text[len(MARKER_PREFIX) :].split())
        lattice = None
        if "pose" in kv:
            n, e, level = (int(v) for v in kv["pose"].split("/"))
            lattice = (n, e, level)
        return PhotoMarker(
            time_s,
            int(kv["step"]),
            int(kv["uav"]),
            int(kv["photo"]),
            float.fromhex(kv["n"]),
            float.fromhex(kv["e"]),
            float.fromhex(kv["u"]),
            lattice,
        )
    except (KeyError, ValueError):
        return None  # someone else's text that happens to start so: not ours


class MarkerReader:
    """Reassembles markers from STATUSTEXT chunks, message by message."""

    def __init__(self) -> None:
        self._parts: dict[tuple[int, int, int], list[str]] = {}

    def feed(self, msg: Message, time_s: float) -> PhotoMarker | None:
        """A STATUSTEXT; the marker it completes, if any."""
        text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
        text = text.rstrip("\x00")
        text_id = getattr(msg, "id", 0)
        if not text_id:
            return _decode(text, time_s)
        key = (msg.get_srcSystem(), msg.get_srcComponent(), text_id)
        if getattr(msg, "chunk_seq", 0) == 0:
            self._parts[key] = []
        parts = self._parts.get(key)
        if parts is None:
            return None  # a chunk whose start the log lost
        parts.append(text)
        if len(text) == _CHUNK:
            return None  # more to come
        del self._parts[key]
        return _decode("".join(parts), time_s)
