"""MAVLink commands over pymavlink: COMMAND_LONG, its COMMAND_ACK, and the retries.

The command protocol (docs/mavlink.md): the ground station sends COMMAND_LONG to the
autopilot and waits for the COMMAND_ACK of that command; without an answer within
0.5 s it sends it again with ``confirmation`` counted up, three times, as MAVSDK and
QGroundControl do. An ACK of MAV_RESULT_IN_PROGRESS is not the answer (the final one
follows); an ACK addressed to another ground station is not ours.

On a lossy radio a command may be carried out while every ACK is lost. A command whose
effect telemetry shows (a mode, arming) is given that ``effect``: after unanswered tries
the bridge watches for it (``EFFECT_WAIT_S``) before another round of tries, and counts
the command as accepted once it shows. Such commands are idempotent (a mode already
entered, a vehicle already armed), so a repeat does no harm.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable

from mavlink_bridge.dialect import Message, mav
from mavlink_bridge.errors import CommandRejected
from mavlink_bridge.link import Link
from mavlink_bridge.tasks import ask

__all__ = [
    "ACK_RETRIES",
    "ACK_TIMEOUT_S",
    "EFFECT_ROUNDS",
    "EFFECT_WAIT_S",
    "Commands",
    "command_name",
    "result_name",
]

ACK_TIMEOUT_S = 0.5  # MAVSDK's and QGroundControl's
ACK_RETRIES = 3
EFFECT_WAIT_S = 1.5  # a heartbeat a second, one of them lost
EFFECT_ROUNDS = 2


def result_name(result: int) -> str:
    """``MAV_RESULT_ACCEPTED`` for 0, and so on (the number if unknown)."""
    entry = mav.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else str(result)


def command_name(command: int) -> str:
    """``MAV_CMD_NAV_TAKEOFF`` for 22, and so on (the number if unknown)."""
    entry = mav.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else str(command)


class Commands:
    """Commands to one vehicle, and the ACKs they wait for.

    Parameters
    ----------
    link : Link
    system_id : callable
        The vehicle's system id (known once its heartbeat came).
    reason : callable
        The vehicle's latest STATUSTEXT: why it refused.
    check_link : callable
        Raises if the link is lost (an unanswered command says so rather than
        "no COMMAND_ACK").
    """

    def __init__(
        self,
        link: Link,
        *,
        system_id: Callable[[], int],
        reason: Callable[[], str],
        check_link: Callable[[], None],
    ) -> None:
        self._link = link
        self._system_id = system_id
        self._reason = reason
        self._check_link = check_link
        self._acks: dict[int, asyncio.Future[int]] = {}

    def on_ack(self, msg: Message) -> None:
        """A COMMAND_ACK from the vehicle: the answer of the command waiting for it."""
        fut = self._acks.get(msg.command)
        system, component = self._link.source
        # MAVLink 1 ACKs have no target (0); another ground station's are not ours.
        for_us = getattr(msg, "target_system", 0) in (0, system) and getattr(
            msg, "target_component", 0
        ) in (0, component)
        if (
            fut is not None
            and for_us
            and not fut.done()
            and msg.result != mav.MAV_RESULT_IN_PROGRESS
        ):
            fut.set_result(msg.result)

    def send(self, command: int, *params: float, confirmation: int = 0) -> None:
        """COMMAND_LONG with its 7 params, once, without waiting for an answer."""
        self._link.mav.command_long_send(
            self._system_id(), mav.MAV_COMP_ID_AUTOPILOT1, command, confirmation, *params
        )

    async def result(
        self,
        command: int,
        params: tuple[float, ...],
        *,
        effect: Callable[[], bool] | None = None,
    ) -> int:
        """Send ``command`` and return the MAV_RESULT of its ACK: ``ACK_TIMEOUT_S`` for an
        answer, then up to ``ACK_RETRIES`` more tries. With ``effect`` (true once
        telemetry shows the command carried out), unanswered tries are followed by up
        to ``EFFECT_WAIT_S`` of watching for it (ACCEPTED if it shows) and another
        round, ``EFFECT_ROUNDS`` in all.

        Raises
        ------
        LinkLost
            No answer, and the vehicle went silent.
        CommandRejected
            No answer (``result`` ``"no COMMAND_ACK"``).
        """
        rounds = EFFECT_ROUNDS if effect is not None else 1
        for _ in range(rounds):
            result = await ask(
                lambda attempt: self.send(command, *params, confirmation=attempt),
                self._acks,
                command,
                timeout_s=ACK_TIMEOUT_S,
                tries=ACK_RETRIES + 1,
            )
            if result is not None:
                return result
            self._check_link()
            if effect is not None and await _shows(effect, EFFECT_WAIT_S):
                return int(mav.MAV_RESULT_ACCEPTED)  # carried out; its ACKs were lost
        raise CommandRejected(
            command_name(command),
            "no COMMAND_ACK",
            hint=f"no answer to {rounds * (ACK_RETRIES + 1)} tries of {ACK_TIMEOUT_S} s",
        )

    async def run(
        self, command: int, *params: float, effect: Callable[[], bool] | None = None
    ) -> int:
        """Send ``command`` with its 7 params and wait until it is accepted (see
        :meth:`result` for ``effect``).

        Raises
        ------
        CommandRejected
            Any other result, with the vehicle's reason; or no answer.
        LinkLost
        """
        result = await self.result(command, params, effect=effect)
        if result != mav.MAV_RESULT_ACCEPTED:
            raise CommandRejected(command_name(command), result_name(result), reason=self._reason())
        return result


async def _shows(effect: Callable[[], bool], within_s: float) -> bool:
    """Whether ``effect()`` becomes true within ``within_s`` (polled every 50 ms)."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + within_s
    while not effect():
        if loop.time() >= deadline:
            return False
        await asyncio.sleep(0.05)
    return True
