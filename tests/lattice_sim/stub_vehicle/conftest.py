"""Fixtures of the stub vehicle's tests: socket-free autopilots and messages off the wire."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from lattice_sim.stub_vehicle.autopilot import Autopilot
from lattice_sim.stub_vehicle.config import StubConfig
from mavlink_bridge.dialect import mav


class Sent(list):
    """What an autopilot sent, in order, with views for assertions."""

    def texts(self) -> list[str]:
        return [m.text for m in self if m.get_type() == "STATUSTEXT"]

    def of_type(self, kind: str) -> list[Any]:
        return [m for m in self if m.get_type() == kind]


@pytest.fixture
def recorder() -> type[Sent]:
    """The outbox class: ``recorder()`` is an empty list of sent messages with
    ``texts()`` and ``of_type(kind)``."""
    return Sent


@pytest.fixture
def make_autopilot() -> Callable[..., tuple[Autopilot, Sent, dict[int, list[Any]]]]:
    """``make_autopilot(flavour="px4", **config)``: ``(autopilot, outbox, mission
    lists)`` with no sockets; the lists are the mission protocol's (0 mission,
    1 geofence, 2 rally)."""

    def make(flavour: str = "px4", **config: Any) -> tuple[Autopilot, Sent, dict]:
        outbox = Sent()
        lists: dict[int, list[Any]] = {0: [], 1: [], 2: []}
        return Autopilot(StubConfig(flavour=flavour, **config), outbox.append, lists), outbox, lists

    return make


@pytest.fixture
def fly() -> Callable[..., None]:
    """``fly(autopilot, seconds, dt_s=0.05, until=None)``: advance vehicle time in
    steps, stopping early once ``until()`` holds; returns whether it did."""

    def run(ap: Autopilot, seconds: float, dt_s: float = 0.05, until=None) -> bool:
        for _ in range(round(seconds / dt_s)):
            ap.advance(dt_s)
            if until is not None and until():
                return True
        return until is None

    return run


@pytest.fixture
def wire() -> Callable[..., Any]:
    """``wire(msg, system=255, component=190)``: ``msg`` as the stub receives it,
    packed by that sender and parsed back (so it has a source system and component)."""
    senders: dict[tuple[int, int], Any] = {}

    def through(msg: Any, system: int = 255, component: int = 190) -> Any:
        sender = senders.setdefault(
            (system, component), mav.MAVLink(None, srcSystem=system, srcComponent=component)
        )
        parsed = mav.MAVLink(None).parse_buffer(msg.pack(sender))
        assert parsed is not None and len(parsed) == 1
        return parsed[0]

    return through
