"""Fixtures of the bridge's tests that need no vehicle: MAVLink messages as received."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from mavlink_bridge.dialect import mav


def _received(msg: Any, system: int = 1, component: int = 1) -> Any:
    sender = mav.MAVLink(None, srcSystem=system, srcComponent=component)
    (parsed,) = mav.MAVLink(None).parse_buffer(msg.pack(sender))
    return parsed


@pytest.fixture
def received() -> Callable[..., Any]:
    """``received(msg, system=1, component=1)``: the pymavlink message ``msg`` as a link
    parses it when ``system``/``component`` sent it (source set, text decoded)."""
    return _received
