"""Who the vehicle is, its mode and armed flag, and what it said: from its messages."""

import math

import pytest

from mavlink_bridge.dialect import mav
from mavlink_bridge.modes import custom_mode
from mavlink_bridge.state import StatusTexts, VehicleState

ARMED = mav.MAV_MODE_FLAG_SAFETY_ARMED | mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


class Clock:
    def __init__(self) -> None:
        self.t_s = 100.0

    def __call__(self) -> float:
        return self.t_s


def heartbeat(autopilot=mav.MAV_AUTOPILOT_PX4, *, kind=mav.MAV_TYPE_QUADROTOR, base=0, custom=0):
    return mav.MAVLink_heartbeat_message(kind, autopilot, base, custom, 3, 3)


def statustext(text: str):
    return mav.MAVLink_statustext_message(mav.MAV_SEVERITY_INFO, text.encode())


def test_ground_stations_other_components_and_invalid_autopilots_are_not_the_vehicle(received):
    state = VehicleState()
    ignored = [
        received(heartbeat(mav.MAV_AUTOPILOT_INVALID, kind=mav.MAV_TYPE_GCS), 255, 190),
        received(heartbeat(mav.MAV_AUTOPILOT_PX4, kind=mav.MAV_TYPE_GCS), 7, 1),
        received(heartbeat(mav.MAV_AUTOPILOT_INVALID), 2, 1),
        received(heartbeat(mav.MAV_AUTOPILOT_PX4), 3, 100),  # a camera of system 3
        received(statustext("not yet"), 4, 1),  # before any heartbeat
    ]
    assert [state.hear(m) for m in ignored] == [None] * 5
    assert (state.system_id, state.autopilot, state.mode) == (0, -1, "UNKNOWN")
    assert state.last_heard_s == -math.inf and state.texts.since(-math.inf) == []


@pytest.mark.parametrize(
    ("autopilot", "flavour", "mode"),
    [
        (mav.MAV_AUTOPILOT_PX4, "px4", "OFFBOARD"),
        (mav.MAV_AUTOPILOT_ARDUPILOTMEGA, "ardupilot", "GUIDED"),
    ],
)
def test_the_first_autopilot_is_ours_with_its_family_mode_and_armed_flag(
    received, autopilot, flavour, mode
):
    state = VehicleState()
    hb = heartbeat(autopilot, base=ARMED, custom=custom_mode(flavour, mode))
    assert state.hear(received(hb, 5, 1)) == "HEARTBEAT"
    assert (state.system_id, state.autopilot, state.flavour) == (5, autopilot, flavour)
    assert (state.mode, state.armed) == (mode, True)
    assert state.hear(received(heartbeat(autopilot, custom=custom_mode(flavour, "LAND")), 5, 1))
    assert (state.mode, state.armed) == ("LAND", False)


def test_after_that_only_our_autopilot_counts(received):
    clock = Clock()
    state = VehicleState(clock=clock)
    state.hear(received(heartbeat(custom=custom_mode("px4", "HOLD")), 1, 1))
    assert state.last_heard_s == 100.0
    clock.t_s = 101.5
    other = heartbeat(custom=custom_mode("px4", "RTL"), base=ARMED)
    assert state.hear(received(other, 2, 1)) is None
    assert state.hear(received(statustext("other vehicle"), 2, 1)) is None
    assert state.hear(received(statustext("gimbal"), 1, 154)) is None
    assert (state.system_id, state.mode, state.armed) == (1, "HOLD", False)
    assert state.silent_s() == pytest.approx(1.5)
    assert state.hear(received(statustext("PreArm: Need 3D Fix"), 1, 1)) == "STATUSTEXT"
    assert state.silent_s() == 0.0
    assert state.texts.since(-math.inf) == ["PreArm: Need 3D Fix"]


def test_an_unknown_mode_number_is_named_by_its_number(received):
    state = VehicleState()
    state.hear(received(heartbeat(mav.MAV_AUTOPILOT_ARDUPILOTMEGA, custom=250), 1, 1))
    assert state.mode == "UNKNOWN(250)"


def test_texts_since_a_time_and_the_reason_of_the_last_second():
    clock = Clock()
    texts = StatusTexts(maxlen=3, clock=clock)
    for text in ("a", "b", "c", "d"):
        texts.add(text)
        clock.t_s += 1.0
    assert texts.since(-math.inf) == ["b", "c", "d"]  # the oldest one dropped
    assert texts.since(102.0) == ["c", "d"]
    assert texts.reason() == "d"  # said 1.0 s ago: within the last second
    clock.t_s += 0.25
    assert texts.reason() == ""
    assert texts.reason(within_s=2.0) == "d"


def test_chunked_lines_are_joined_and_px4s_closing_tab_dropped(received):
    """As PX4 1.16 SITL sent them; the error used to quote ")\\t" alone."""
    state = VehicleState(clock=Clock())
    state.hear(received(heartbeat(), 1, 1))

    def text(t: str, text_id: int = 0, seq: int = 0):
        msg = mav.MAVLink_statustext_message(mav.MAV_SEVERITY_INFO, t.encode(), text_id, seq)
        return state.hear(received(msg, 1, 1))

    first = "RTL: start return at 499 m (10 m above destination"
    assert len(first) == 50
    text("Armed by external command\t", 1)
    text(first, 4, 0)
    assert state.texts.since(-math.inf) == ["Armed by external command"]  # waits for the rest
    text(")\t", 4, 1)
    text("Arming denied: Resolve system health failures first\t"[:50], 9, 0)
    text("PreArm: Need 3D Fix")  # id 0: not chunked
    text("t\t", 9, 1)  # what the arming error used to quote as the reason
    assert state.texts.since(-math.inf) == [
        "Armed by external command",
        "RTL: start return at 499 m (10 m above destination)",
        "PreArm: Need 3D Fix",
        "Arming denied: Resolve system health failures first",
    ]
