"""Parameters over plain MAVLink: read one, write one and see the vehicle's echo.

The parameter protocol (docs/mavlink.md): PARAM_REQUEST_READ is answered with the
PARAM_VALUE of that name; PARAM_SET is answered with a PARAM_VALUE of the value the
vehicle now holds (its echo is the only confirmation). Without an answer within 0.5 s
the request is sent again, three times, as MAVSDK does. Used where a backend needs
parameters beneath its own API (the legacy fence protocol).
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable

from mavlink_bridge.dialect import Message, mav
from mavlink_bridge.errors import BridgeError
from mavlink_bridge.link import Link
from mavlink_bridge.tasks import ask

__all__ = ["ParamError", "Params"]

_ANSWER_TIMEOUT_S = 0.5
_RETRIES = 3


class ParamError(BridgeError):
    """A parameter the vehicle does not have, or would not set."""


class Params:
    """Parameters of one vehicle.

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
        self, link: Link, url: str, *, system_id: Callable[[], int], check_link: Callable[[], None]
    ) -> None:
        self._link, self._url = link, url
        self._system_id, self._check_link = system_id, check_link
        self._waiting: dict[str, asyncio.Future[float]] = {}

    def on_message(self, msg: Message) -> None:
        """A PARAM_VALUE from the vehicle: the answer to whoever waits for that name."""
        name = _name(msg.param_id)
        fut = self._waiting.get(name)
        if fut is not None and not fut.done():
            fut.set_result(float(msg.param_value))

    async def get(self, name: str) -> float:
        """The value of ``name``.

        Raises
        ------
        ParamError
            No answer (the vehicle has no such parameter).
        LinkLost
        """
        system = self._system_id()
        return await self._ask(
            name,
            lambda: self._link.mav.param_request_read_send(
                system, mav.MAV_COMP_ID_AUTOPILOT1, name.encode(), -1
            ),
        )

    async def set(self, name: str, value: float) -> None:
        """Set ``name`` to ``value`` and check the vehicle's echo.

        Raises
        ------
        ParamError
            No echo, or the vehicle kept another value.
        LinkLost
        """
        system = self._system_id()
        held = await self._ask(
            name,
            lambda: self._link.mav.param_set_send(
                system, mav.MAV_COMP_ID_AUTOPILOT1, name.encode(), float(value),
                mav.MAV_PARAM_TYPE_REAL32,
            ),
        )  # fmt: skip
        if not math.isclose(held, value, rel_tol=1e-6, abs_tol=1e-6):
            raise ParamError(f"{self._url}: {name} set to {value:g}, the vehicle holds {held:g}")

    async def _ask(self, name: str, send: Callable[[], None]) -> float:
        value = await ask(
            lambda _: send(), self._waiting, name, timeout_s=_ANSWER_TIMEOUT_S, tries=_RETRIES + 1
        )
        if value is not None:
            return value
        self._check_link()
        raise ParamError(
            f"{self._url}: no answer about parameter {name} (does the vehicle have it?)"
        )


def _name(raw: str | bytes) -> str:
    text = raw.decode("ascii", "replace") if isinstance(raw, bytes) else raw
    return text.split("\0", 1)[0]
