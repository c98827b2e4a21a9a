"""One MAVLink link (UDP, TCP or serial) read on the asyncio loop, with its ``.tlog``.

Both backends fly through a :class:`Link`: pymavlink parses its messages, MAVSDK is
handed the raw bytes (its ``raw://`` connection) and gives back the bytes it sends.
So both spell URLs the same way, both record the same ``.tlog`` (every packet, both
directions), and both know when the vehicle last spoke.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mavlink_bridge import signing
from mavlink_bridge.dialect import Connection, Message, mav, mavlink2_connection
from mavlink_bridge.errors import LinkOpenError
from mavlink_bridge.frames import ConnectionUrl, parse_url
from mavlink_bridge.logs.markers import encode_marker
from mavlink_bridge.logs.records import PhotoMarker
from mavlink_bridge.logs.tlog import TlogWriter

__all__ = ["GCS_COMPONENT", "GCS_SYSTEM", "Link", "MessageHandler"]

_log = logging.getLogger("mavlink_bridge.link")
GCS_SYSTEM = 255  # a ground station's usual system id
GCS_COMPONENT = 190  # MAV_COMP_ID_MISSIONPLANNER
_READ_BYTES = 65536

MessageHandler = Callable[[Message], None]


class Link:
    """An open MAVLink connection.

    Parameters
    ----------
    url : str
        Either spelling (``udpin:127.0.0.1:14540``, ``udpin://127.0.0.1:14540``,
        ``tcp:127.0.0.1:5760``, ``serial:///dev/ttyUSB0:57600``).
    tlog : str or Path, optional
        Record every packet, both directions, to this file.
    signing_key : bytes, optional
        Sign every packet sent, raw ones included (MAVSDK's, re-signed), and pass on
        (to message and byte handlers, and to the tlog) only the packets that are
        signed with it and newer than the last of their stream (and RADIO_STATUS).

    Attributes
    ----------
    peer_closed : bool
        A TCP peer closed the connection (SITL or MAVProxy went away).
    source : (int, int)
        The system and component id this end sends as.
    """

    def __init__(
        self, url: str, *, tlog: str | Path | None = None, signing_key: bytes | None = None
    ) -> None:
        self.url = url
        self._key = signing_key
        self.rejected = 0  # packets signing refused
        self.parsed: ConnectionUrl = parse_url(url)
        self.tlog = TlogWriter(tlog) if tlog is not None else None
        self._notes = 0
        self._note_encoder = mav.MAVLink(None, srcSystem=GCS_SYSTEM, srcComponent=GCS_COMPONENT)
        self.closed = False
        self.peer_closed = False
        self.source = (GCS_SYSTEM, GCS_COMPONENT)
        self._conn: Connection | None = None
        self._fd: int | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._message_handlers: list[MessageHandler] = []
        self._byte_handlers: list[Callable[[bytes], None]] = []
        # A private parser splits the byte stream into packets (for the tlog) and
        # messages; the connection's own is used for sending only.
        self._parser = mav.MAVLink(None)
        self._parser.robust_parsing = True
        self._out_parser = mav.MAVLink(None)
        self._out_parser.robust_parsing = True
        # Raw packets from others (MAVSDK) are signed again by an encoder of their own
        # identity: (system, component) -> encoder.
        self._signers: dict[tuple[int, int], Any] = {}
        if signing_key is not None:
            signing.enable(self._parser, signing_key)

    # ---- life cycle ---------------------------------------------------------------

    async def open(
        self, *, source_system: int = GCS_SYSTEM, source_component: int = GCS_COMPONENT
    ) -> Link:
        """Open the port (TCP connects, with a 1 s timeout per try) and start reading.

        ``source_system`` and ``source_component`` are what this end sends as; answers
        addressed to another ground station are not ours (:attr:`source`).
        """
        p = self.parsed
        self.source = (source_system, source_component)
        kwargs: dict[str, object] = {
            "source_system": source_system,
            "source_component": source_component,
            **p.pymavlink_kwargs(),
        }
        if p.scheme == "tcp":
            kwargs.update(retries=0, autoreconnect=False)
        try:
            conn = await asyncio.to_thread(mavlink2_connection, p.pymavlink, **kwargs)
        except OSError as exc:  # no such device, port taken, TCP refused
            raise LinkOpenError(self.url, exc) from exc
        conn.mav.set_send_callback(self._sent_message)
        if self._key is not None:
            signing.enable(conn.mav, self._key)
        self._note_encoder = mav.MAVLink(
            None, srcSystem=source_system, srcComponent=source_component
        )
        self._conn = conn
        self._loop = asyncio.get_running_loop()
        self._watch()
        return self

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        if self._loop is not None and self._fd is not None:
            with contextlib.suppress(Exception):
                self._loop.remove_reader(self._fd)
        if self._conn is not None:
            with contextlib.suppress(Exception):
                self._conn.close()
        if self.tlog is not None:
            self.tlog.close()

    # ---- receiving ---------------------------------------------------------------

    def on_message(self, handler: MessageHandler) -> None:
        """Call ``handler(msg)`` (on the loop) for every parsed incoming message."""
        self._message_handlers.append(handler)

    def on_bytes(self, handler: Callable[[bytes], None]) -> None:
        """Call ``handler(data)`` (on the loop) with every chunk of incoming bytes."""
        self._byte_handlers.append(handler)

    def _watch(self) -> None:
        assert self._conn is not None and self._loop is not None
        fd = self._conn.fd if self._conn.fd is not None else self._conn.port.fileno()
        if fd != self._fd:
            if self._fd is not None:
                self._loop.remove_reader(self._fd)
            self._fd = fd
            self._loop.add_reader(fd, self._readable)

    def _readable(self) -> None:
        conn = self._conn
        if conn is None or self.closed:
            return
        stream = self.parsed.scheme in ("tcp", "tcpin") and getattr(conn, "port", None)
        while True:
            try:
                # TCP straight from the socket: pymavlink's recv prints on EOF and
                # leaves the socket readable, which would spin this reader.
                data = conn.port.recv(_READ_BYTES) if stream else conn.recv(_READ_BYTES)
            except BlockingIOError:
                break
            except OSError:
                data = b""
                if stream:
                    self._peer_closed()
                    return
            if not data:
                if stream:
                    self._peer_closed()  # readable with nothing to read: end of stream
                    return
                break
            self._received(bytes(data))
        if self.parsed.scheme == "tcpin":
            self._watch()  # the listening socket becomes the accepted one

    def _peer_closed(self) -> None:
        if self._loop is not None and self._fd is not None:
            self._loop.remove_reader(self._fd)
        self._fd = None
        self.peer_closed = True

    def _received(self, data: bytes) -> None:
        if self._key is None:  # MAVSDK parses the stream itself
            for handler in self._byte_handlers:
                handler(data)
        try:
            messages = self._parser.parse_buffer(data) or []
        except Exception as exc:  # a corrupt chunk must not stop the link
            _log.debug("%s: dropped %d bytes that do not parse: %r", self.url, len(data), exc)
            messages = []
        now = time.time()
        for msg in messages:
            if msg.get_type() == "BAD_DATA":
                self.rejected += self._key is not None and signing.rejection(msg) is not None
                continue
            self._pass(msg, now)

    def _pass(self, msg: Message, now: float) -> None:
        packet = msg.get_msgbuf()
        if self._key is not None:  # MAVSDK gets only the packets that passed
            for handler in self._byte_handlers:
                handler(bytes(packet))
        if self.tlog is not None:
            self.tlog.write(packet, now)
        for handler in self._message_handlers:
            handler(msg)

    # ---- sending ------------------------------------------------------------------

    @property
    def mav(self) -> Any:
        """pymavlink's encoder for this link: ``link.mav.command_long_send(...)``."""
        assert self._conn is not None, "open() the link first"
        return self._conn.mav

    def note_photo(self, marker: PhotoMarker) -> None:
        """Write a photo marker into the ``.tlog`` (only there: the vehicle never sees
        it), from this link's own system and component."""
        if self.tlog is None:
            return
        self._notes += 1
        text_id = (self._notes - 1) % 65535 + 1
        for packet in encode_marker(self._note_encoder, marker, text_id):
            self.tlog.write(packet)

    def _sent_message(self, msg: Message) -> None:
        if self.tlog is not None:
            self.tlog.write(msg.get_msgbuf())

    def send_bytes(self, data: bytes) -> None:
        """Write raw packets (MAVSDK's output); safe from any thread: the write happens
        on the loop, where pymavlink's UDP client list is also updated."""
        if self.closed or self._loop is None:
            return
        try:
            self._loop.call_soon_threadsafe(self._write, bytes(data))
        except RuntimeError:  # the loop has closed
            pass

    def _write(self, data: bytes) -> None:
        if self.closed or self._conn is None:
            return
        if self._key is not None:
            self._write_signed(data)
            return
        self._conn.write(data)
        if self.tlog is not None:
            for msg in self._out_parser.parse_buffer(data) or []:
                self.tlog.write(msg.get_msgbuf())

    def _write_signed(self, data: bytes) -> None:
        """Sign raw packets (MAVSDK has no signing) as their sender, then send them."""
        assert self._conn is not None and self._key is not None
        for msg in self._out_parser.parse_buffer(data) or []:
            if msg.get_type() == "BAD_DATA":
                continue
            sender = (msg.get_srcSystem(), msg.get_srcComponent())
            signer = self._signers.get(sender)
            if signer is None:
                signer = mav.MAVLink(None, srcSystem=sender[0], srcComponent=sender[1])
                signing.enable(signer, self._key)
                self._signers[sender] = signer
            signer.seq = msg.get_seq()
            packet = msg.pack(signer)
            self._conn.write(packet)
            if self.tlog is not None:
                self.tlog.write(packet)
