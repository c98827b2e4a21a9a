"""COMMAND_LONG and its ACK: the answer taken, retries counted, refusals named."""

import asyncio
import time

import pytest

from mavlink_bridge.dialect import mav
from mavlink_bridge.errors import CommandRejected, LinkLost
from mavlink_bridge.pymavlink_commands import Commands, command_name, result_name

TAKEOFF = mav.MAV_CMD_NAV_TAKEOFF
PARAMS = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 5.0)


class Vehicle:
    """Answers each COMMAND_LONG it gets with the next of ``answers`` (a list of ACKs,
    or None for silence), on the loop, as a link would."""

    def __init__(self, answers):
        self.answers, self.sent, self.mav = list(answers), [], self
        self.source = (255, 190)  # what the link sends as
        self.commands: Commands | None = None

    def command_long_send(self, *fields):
        self.sent.append(fields)
        acks = self.answers.pop(0) if self.answers else None
        for ack in acks or ():
            asyncio.get_running_loop().call_soon(self.commands.on_ack, ack)


def ack(result, command=TAKEOFF, target_system=255, target_component=190):
    return mav.MAVLink_command_ack_message(command, result, 0, 0, target_system, target_component)


def run(answers, coro_of, *, check_link=lambda: None):
    vehicle = Vehicle(answers)
    commands = Commands(
        vehicle, system_id=lambda: 3, reason=lambda: "PreArm: Throttle not down",
        check_link=check_link,
    )  # fmt: skip
    vehicle.commands = commands

    async def main():
        return await coro_of(commands)

    return asyncio.run(main()), vehicle.sent


def test_an_accepted_command_is_sent_once_to_the_autopilot():
    result, sent = run([[ack(mav.MAV_RESULT_ACCEPTED)]], lambda c: c.run(TAKEOFF, *PARAMS))
    assert result == mav.MAV_RESULT_ACCEPTED
    assert sent == [(3, 1, TAKEOFF, 0, *PARAMS)]


def test_in_progress_and_acks_for_another_ground_station_are_not_the_answer():
    answers = [[
        ack(mav.MAV_RESULT_IN_PROGRESS),
        ack(mav.MAV_RESULT_DENIED, target_system=42),  # QGroundControl's, not ours
        # Another component of our system (MAVSDK's, beside our own raw commands).
        ack(mav.MAV_RESULT_DENIED, target_component=195),
        ack(mav.MAV_RESULT_DENIED, command=mav.MAV_CMD_NAV_LAND),  # another command's
        ack(mav.MAV_RESULT_ACCEPTED, target_system=0),  # broadcast: ours too
    ]]  # fmt: skip
    result, sent = run(answers, lambda c: c.result(TAKEOFF, PARAMS))
    assert result == mav.MAV_RESULT_ACCEPTED and len(sent) == 1


def test_a_lost_packet_is_retried_with_the_confirmation_counted_up():
    answers = [None, None, [ack(mav.MAV_RESULT_ACCEPTED)]]
    t0 = time.monotonic()
    result, sent = run(answers, lambda c: c.result(TAKEOFF, PARAMS))
    assert result == mav.MAV_RESULT_ACCEPTED
    assert [s[3] for s in sent] == [0, 1, 2]
    assert 0.95 < time.monotonic() - t0 < 1.5  # two ACK timeouts of 0.5 s


def test_no_answer_to_four_tries_of_half_a_second_is_a_rejection_with_the_hint():
    t0 = time.monotonic()
    with pytest.raises(CommandRejected) as info:
        run([], lambda c: c.run(TAKEOFF, *PARAMS))
    assert 1.95 < time.monotonic() - t0 < 2.6
    err = info.value
    assert (err.command, err.result) == ("MAV_CMD_NAV_TAKEOFF", "no COMMAND_ACK")
    assert err.hint == "no answer to 4 tries of 0.5 s" and err.hint in str(err)


def test_no_answer_from_a_silent_vehicle_is_a_lost_link():
    def lost():
        raise LinkLost("udpin://x:1", 3.5)

    with pytest.raises(LinkLost):
        run([], lambda c: c.result(TAKEOFF, PARAMS), check_link=lost)


def test_a_refusal_names_the_command_the_result_and_the_vehicles_reason():
    with pytest.raises(CommandRejected) as info:
        run([[ack(mav.MAV_RESULT_DENIED)]], lambda c: c.run(TAKEOFF, *PARAMS))
    err = info.value
    assert (err.command, err.result) == ("MAV_CMD_NAV_TAKEOFF", "MAV_RESULT_DENIED")
    assert err.reason == "PreArm: Throttle not down" and err.reason in str(err)


def test_names_of_unknown_numbers_are_the_numbers():
    assert command_name(mav.MAV_CMD_DO_SET_MODE) == "MAV_CMD_DO_SET_MODE"
    assert result_name(mav.MAV_RESULT_UNSUPPORTED) == "MAV_RESULT_UNSUPPORTED"
    assert (command_name(65000), result_name(77)) == ("65000", "77")


def test_a_command_whose_acks_were_all_lost_counts_once_its_effect_shows():
    """The command got through, every ACK was lost: telemetry shows the effect."""
    shown_at = time.monotonic() + 2.3  # a heartbeat after the four tries

    result, sent = run(
        [], lambda c: c.run(TAKEOFF, *PARAMS, effect=lambda: time.monotonic() > shown_at)
    )
    assert result == mav.MAV_RESULT_ACCEPTED and len(sent) == 4  # no second round


def test_without_its_effect_an_unanswered_command_gets_a_second_round_then_fails():
    t0 = time.monotonic()
    with pytest.raises(CommandRejected) as info:
        run([], lambda c: c.result(TAKEOFF, PARAMS, effect=lambda: False))
    assert info.value.result == "no COMMAND_ACK" and "8 tries of 0.5 s" in str(info.value)
    assert 2 * 2.0 + 2 * 1.5 - 0.2 < time.monotonic() - t0 < 2 * 2.0 + 2 * 1.5 + 1.0
    answers = [None] * 4 + [[ack(mav.MAV_RESULT_ACCEPTED)]]  # the second round is answered
    result, sent = run(answers, lambda c: c.result(TAKEOFF, PARAMS, effect=lambda: False))
    assert result == mav.MAV_RESULT_ACCEPTED and [s[3] for s in sent] == [0, 1, 2, 3, 0]
