"""The stub vehicle's MAVLink links, with the faults tests ask for.

One or more pymavlink endpoints (``udpout:HOST:PORT``, ``udpin:HOST:PORT``) speaking
MAVLink 2 from the vehicle's system id, component 1 (``docs/mavlink.md``). Every
packet sent goes out on all of them; packets are dropped at random both ways, delayed
by a fixed latency, or all dropped while the link is cut. Every random draw comes from
:attr:`Faults.seed`: the GPS noise of the reported positions from one generator, and the
fate of the n-th packet of each message type in each direction from a generator of its
own. So which MISSION_ITEM_INT is lost does not depend on how many telemetry packets
happened to go between them, and a seeded test meets the same losses on a loaded
machine as on an idle one.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from mavlink_bridge.dialect import Connection, Message, mavlink2_connection
from mavlink_bridge.signing import enable as enable_signing
from mavlink_bridge.signing import rejection

__all__ = ["Faults", "FaultyLink"]

_IN, _OUT = 0, 1  # the directions, in the seeds of the loss draws


@dataclass(frozen=True)
class Faults:
    """Link faults on demand, for tests; every draw comes from ``seed``.

    Parameters
    ----------
    loss_in, loss_out : float
        Probability that a received / sent packet is dropped.
    latency_s : float
        Wall-clock delay added to every packet, each way (a round trip takes twice).
    seed : int
    """

    loss_in: float = 0.0
    loss_out: float = 0.0
    latency_s: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("loss_in", "loss_out"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)!r}")
        if self.latency_s < 0:
            raise ValueError(f"latency_s must be >= 0, got {self.latency_s!r}")


class FaultyLink:
    """The vehicle's connections, sending and receiving through the injected faults.

    Parameters
    ----------
    endpoints : tuple of str
        pymavlink connection strings.
    system_id : int
        The vehicle's MAVLink system id (component 1).
    faults : Faults
    signing_key : bytes, optional
        Sign everything sent; drop what arrives unsigned, wrongly signed or replayed
        (listed in :attr:`rejected`).
    """

    def __init__(
        self,
        endpoints: tuple[str, ...],
        system_id: int,
        faults: Faults,
        signing_key: bytes | None = None,
    ) -> None:
        self.faults = faults
        self.connections: tuple[Connection, ...] = tuple(
            mavlink2_connection(url, source_system=system_id, source_component=1)
            for url in endpoints
        )
        if signing_key is not None:
            for connection in self.connections:
                enable_signing(connection.mav, signing_key)
        self.rejected: list[str] = []  # what signing refused since the last look
        self._rng = np.random.default_rng(faults.seed)
        self._loss_rngs: dict[tuple[int, int], np.random.Generator] = {}
        # Packets seen and lost to the loss draws (not to a cut), per direction.
        self.counts = {"in": [0, 0], "out": [0, 0]}
        self._delayed: list[tuple[float, Message]] = []  # (wall time due, message)
        self._arriving: list[tuple[float, Message]] = []  # received, due later
        self._cut_until = -float("inf")

    @property
    def encoder(self) -> Any:
        """pymavlink's MAVLink object of the first connection (builds messages)."""
        return self.connections[0].mav

    def close(self) -> None:
        for connection in self.connections:
            connection.close()

    def cut(self, duration_s: float) -> None:
        """Drop every packet, both ways, for ``duration_s`` seconds of wall time."""
        self._cut_until = time.monotonic() + duration_s

    def is_cut(self) -> bool:
        return time.monotonic() < self._cut_until

    def gps_noise_m(self, sigma_m: float) -> np.ndarray:
        """A draw of GPS position noise: ndarray, shape (3,), north, east, down (m)."""
        noise: np.ndarray = self._rng.normal(0.0, sigma_m, 3)
        return noise

    def incoming(self) -> Iterator[Message]:
        """The messages that got through the faults and are due (``latency_s`` after
        they arrived)."""
        latency = self.faults.latency_s
        for connection in self.connections:
            while True:
                try:
                    msg = connection.recv_match(blocking=False)
                except (OSError, ValueError):  # a malformed packet or a closed peer
                    break
                if msg is None:
                    break
                if self.is_cut() or self._drop(self.faults.loss_in, _IN, msg):
                    continue
                refused = rejection(msg)
                if refused is not None:
                    self.rejected.append(refused)
                    continue
                if latency <= 0:
                    yield msg
                else:
                    self._arriving.append((time.monotonic() + latency, msg))
        if self._arriving:
            if self.is_cut():  # what was on its way in is lost with the link
                self._arriving.clear()
                return
            now = time.monotonic()
            due = [m for t, m in self._arriving if t <= now]
            self._arriving = [(t, m) for t, m in self._arriving if t > now]
            yield from due

    def send(self, msg: Message) -> None:
        """Send on every connection, unless the faults drop or delay it."""
        if self.is_cut() or self._drop(self.faults.loss_out, _OUT, msg):
            return
        if self.faults.latency_s > 0:
            self._delayed.append((time.monotonic() + self.faults.latency_s, msg))
            return
        self._transmit(msg)

    def flush(self) -> None:
        """Send the delayed packets that are due."""
        if not self._delayed:
            return
        now = time.monotonic()
        due = [m for t, m in self._delayed if t <= now]
        self._delayed = [(t, m) for t, m in self._delayed if t > now]
        for msg in due:
            self._transmit(msg)

    def _drop(self, probability: float, direction: int, msg: Message) -> bool:
        count = self.counts["in" if direction == _IN else "out"]
        count[0] += 1
        if probability <= 0.0:
            return False
        key = (direction, msg.get_msgId() % (1 << 24))  # bad data is -1
        rng = self._loss_rngs.get(key)
        if rng is None:
            rng = self._loss_rngs[key] = np.random.default_rng([self.faults.seed, *key])
        lost = bool(rng.random() < probability)
        count[1] += lost
        return lost

    def summary(self) -> str:
        """The losses so far, in words (for the stub's log)."""
        (seen_in, lost_in), (seen_out, lost_out) = self.counts["in"], self.counts["out"]
        return (
            f"lost {lost_in} of {seen_in} packets received and {lost_out} of {seen_out} sent, "
            f"{self.faults.latency_s:g} s delay each way"
        )

    def _transmit(self, msg: Message) -> None:
        if self.is_cut():
            return  # also what was queued with latency before the cut
        for connection in self.connections:
            try:
                connection.mav.send(msg)
            except OSError:
                pass  # nobody listening on that port yet: UDP drops it, as a radio would
