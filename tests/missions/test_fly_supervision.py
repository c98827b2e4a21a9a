"""How ``fly`` ends: a stop request cancels the mission, never the abort that follows.

Driven with a fleet that flies nothing, so the timing of each signal is exact.
"""

import asyncio
import os
import signal
from types import SimpleNamespace

from missions.fly import _supervise
from missions.signals import StopSignals


class Fleet:
    """What ``_supervise`` uses of a fleet: watchdogs, finish, the vehicle settings."""

    def __init__(self, finish_s: float = 0.3) -> None:
        self.vehicles = [object(), object()]
        self.world = SimpleNamespace(
            config=SimpleNamespace(vehicle=SimpleNamespace(on_abort="rtl", on_finish="rtl"))
        )
        self.finish_s = finish_s
        self.finished: list[str] = []
        self.during_finish: list[object] = []

    async def watch(self, uav: int) -> None:
        await asyncio.sleep(3600)

    async def finish(self, action: str, *, wait_landed: bool) -> list[str]:
        for hook in self.during_finish:
            hook()
        await asyncio.sleep(self.finish_s)  # the vehicles confirming RTL
        self.finished.append(action)
        return [f"UAV {i}: RTL" for i in range(len(self.vehicles))]


def signal_self(signum: int = signal.SIGINT) -> None:
    os.kill(os.getpid(), signum)


def supervise(fleet: Fleet, mission, stop: StopSignals) -> dict:
    facts: dict = {}

    async def main() -> None:
        await _supervise(fleet, mission(), facts, stop)

    with stop.installed():
        asyncio.run(main())
    return facts


def test_a_stop_during_the_mission_aborts_it_and_the_abort_runs_to_its_end():
    fleet = Fleet()

    async def mission() -> None:
        await asyncio.sleep(0.1)
        signal_self(signal.SIGTERM)
        await asyncio.sleep(3600)  # flying, until cancelled

    facts = supervise(fleet, mission, StopSignals())
    assert facts["aborted"] is True and "interrupted" in facts["abort_reason"]
    assert isinstance(facts["abort_exception"], asyncio.CancelledError)
    assert fleet.finished == ["rtl"] and facts["vehicles"] == ["UAV 0: RTL", "UAV 1: RTL"]


def test_a_stop_while_an_error_aborts_the_mission_does_not_cut_the_abort_short():
    fleet = Fleet()
    fleet.during_finish.append(signal_self)  # Ctrl-C while the vehicles are sent home

    async def mission() -> None:
        await asyncio.sleep(0.05)
        raise RuntimeError("UAV 1: the vehicle switched to POSCTL")

    stop = StopSignals()
    facts = supervise(fleet, mission, stop)
    assert stop.requested
    assert facts["aborted"] is True and "POSCTL" in facts["abort_reason"]
    assert fleet.finished == ["rtl"] and len(facts["vehicles"]) == 2


def test_without_a_stop_the_mission_finishes_and_sends_the_vehicles_home():
    fleet = Fleet(finish_s=0.01)

    async def mission() -> None:
        await asyncio.sleep(0.05)

    facts = supervise(fleet, mission, StopSignals())
    assert facts == {"vehicles": ["UAV 0: RTL", "UAV 1: RTL"], "aborted": False}
