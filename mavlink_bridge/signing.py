"""MAVLink 2 message signing: the key, and which packets pass.

A signed packet carries a link id, a 48-bit timestamp (10 µs since 2015-01-01) and the
first 6 bytes of SHA-256(key + packet); a receiver with the key drops a packet whose
signature is wrong, whose timestamp is not newer than the last one of its stream
(link, system, component: a replay), or which is unsigned — except RADIO_STATUS,
which radios inject unsigned (ArduPilot accepts it so too). pymavlink does the checks
(``MAVLink.signing``); this module holds what both ends of our links share.

pymavlink records a stream's timestamp before it checks the signature, so a forged
packet stamped in the future would lock the real sender out (every genuine packet then
looks like a replay); :func:`enable` gives the parser a check that verifies the
signature first.

The key is 32 bytes, read from a file: 64 hexadecimal characters, or else any text,
whose SHA-256 is the key (as MAVProxy's ``signing setup PASSPHRASE`` derives it). The
key itself is never logged, written to a run folder or put in an error message; only
the file's path and a fingerprint (the first 8 hex digits of SHA-256 of the key)
appear.
"""

from __future__ import annotations

import hashlib
import string
import struct
import time
import types
from pathlib import Path
from typing import Any

from mavlink_bridge.dialect import Message, mav

__all__ = [
    "SigningError",
    "accept_unsigned",
    "enable",
    "fingerprint",
    "load_key",
    "rejection",
]

_UNSIGNED_OK = frozenset({mav.MAVLINK_MSG_ID_RADIO_STATUS})
_REJECTED = "Invalid signature"  # pymavlink's reason for every refusal


class SigningError(ValueError):
    """A signing key file that cannot be used (the message names the file, not the key)."""


def load_key(path: str | Path) -> bytes:
    """The 32-byte key in ``path`` (64 hex digits, or a passphrase to hash).

    Raises
    ------
    SigningError
        Missing, unreadable or empty file.
    """
    p = Path(path).expanduser()
    try:
        text = p.read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError) as exc:
        why = exc.__class__.__name__
        raise SigningError(f"signing key file {str(p)!r}: cannot read it ({why})") from None
    if not text:
        raise SigningError(
            f"signing key file {str(p)!r} is empty: put 64 hex digits (a 32-byte key) or a "
            "passphrase in it"
        )
    if len(text) == 64 and all(c in string.hexdigits for c in text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode("utf-8")).digest()


def fingerprint(key: bytes) -> str:
    """What may be shown of a key: 8 hex digits of its SHA-256."""
    return hashlib.sha256(key).hexdigest()[:8]


def accept_unsigned(_mav: Any, msg_id: int) -> bool:
    """pymavlink's ``allow_unsigned_callback``: only RADIO_STATUS passes unsigned."""
    return msg_id in _UNSIGNED_OK


def enable(encoder: Any, key: bytes, *, link_id: int = 0) -> None:
    """Sign what ``encoder`` (a pymavlink ``MAVLink`` object) packs and check what it
    parses, with ``key``; its timestamps start now."""
    s = encoder.signing
    s.secret_key = key
    s.sign_outgoing = True
    s.allow_unsigned_callback = accept_unsigned
    s.link_id = link_id
    s.timestamp = max(s.timestamp, int((time.time() - 1420070400) * 1e5))
    encoder.check_signature = types.MethodType(_check_signature, encoder)


_NEW_STREAM_SLACK = 6000 * 1000  # a new stream may be a minute behind (10 µs units)


def _check_signature(self: Any, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
    """pymavlink's check in the safe order: the signature, then the timestamp (newer
    than the stream's last; a new stream at most a minute behind), and only a genuine
    packet moves the stream's timestamp."""
    s = self.signing
    digest = hashlib.sha256(s.secret_key + bytes(msgbuf[:-6])).digest()[:6]
    if digest != bytes(msgbuf[-6:]):
        return False
    low, high = struct.unpack("<IH", bytes(msgbuf[-12:-6]))
    timestamp = low + (high << 32)
    stream = (msgbuf[-13], src_system, src_component)
    last = s.stream_timestamps.get(stream)
    if last is not None and timestamp <= last:
        return False  # a replay
    if last is None and timestamp + _NEW_STREAM_SLACK < s.timestamp:
        return False  # an old recording
    s.stream_timestamps[stream] = timestamp
    s.timestamp = max(s.timestamp, timestamp)
    return True


def rejection(msg: Message) -> str | None:
    """What a BAD_DATA message says if signing refused it (None for other bad data):
    ``"unsigned COMMAND_LONG"`` or ``"bad signature or replay, COMMAND_LONG"``."""
    if msg.get_type() != "BAD_DATA" or getattr(msg, "reason", "") != _REJECTED:
        return None
    data = bytes(getattr(msg, "data", b""))
    if len(data) < 10 or data[0] != mav.PROTOCOL_MARKER_V2:
        return "unsigned packet"
    msg_id = data[7] | data[8] << 8 | data[9] << 16
    name = mav.mavlink_map[msg_id].msgname if msg_id in mav.mavlink_map else f"message {msg_id}"
    signed = bool(data[2] & mav.MAVLINK_IFLAG_SIGNED)
    return f"bad signature or replay, {name}" if signed else f"unsigned {name}"
