"""The local position target: what goes on the wire, and when ArduPilot's is re-sent."""

import math

from mavlink_bridge import position_target
from mavlink_bridge.dialect import mav
from mavlink_bridge.position_target import PositionTarget

YAW_IGNORE = mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE
POSITION_ONLY = 0b1001_1111_1000  # velocity, acceleration and yaw rate ignored


class Link:
    def __init__(self):
        self.sent, self.mav = [], self

    def set_position_target_local_ned_send(self, *fields):
        self.sent.append(fields)


class Clock:
    def __init__(self):
        self.t_s = 1000.0

    def monotonic(self):
        return self.t_s


def make(monkeypatch, position=None):
    clock = Clock()
    monkeypatch.setattr(position_target, "time", clock)
    link, where = Link(), {"now": position}
    target = PositionTarget(link, system_id=lambda: 4, local_position=lambda: where["now"])
    return target, link.sent, where, clock


def test_a_position_target_in_the_local_frame_with_or_without_yaw(monkeypatch):
    target, sent, _, clock = make(monkeypatch)
    target.send()
    assert sent == []  # nothing to fly yet
    clock.t_s += 2.5
    target.setpoint = (10.0, -5.0, -20.0, math.radians(90.0))
    target.send()
    target.setpoint = (10.0, -5.0, -20.0, math.nan)
    target.send()
    (boot_ms, system, comp, frame, mask, *rest), (_, _, _, _, mask_nan, *rest_nan) = sent
    assert (boot_ms, system, comp, frame) == (2500, 4, 1, mav.MAV_FRAME_LOCAL_NED)
    assert mask == POSITION_ONLY and mask_nan == POSITION_ONLY | YAW_IGNORE
    assert rest == [10.0, -5.0, -20.0, 0, 0, 0, 0, 0, 0, math.radians(90.0), 0]
    assert rest_nan[-2] == 0.0  # a NaN yaw is not sent


def test_px4s_stream_sends_every_time(monkeypatch):
    target, sent, _, _ = make(monkeypatch, (0.0, 0.0, -20.0))
    target.setpoint = (10.0, 0.0, -20.0, 0.0)
    for _ in range(3):
        target.stream()
    assert len(sent) == 3


def test_ardupilots_target_is_re_sent_only_when_the_approach_stalls(monkeypatch):
    target, sent, where, clock = make(monkeypatch, (0.0, 0.0, -20.0))
    target.setpoint = (10.0, 0.0, -20.0, 0.0)
    target.send()  # 10 m to go
    clock.t_s += 0.9
    target.resend_if_stalled()
    assert len(sent) == 1  # checked at most once a second
    clock.t_s += 0.2
    where["now"] = (5.0, 0.0, -20.0)
    target.resend_if_stalled()
    assert len(sent) == 1  # 5 m closer: on its way
    clock.t_s += 0.5
    where["now"] = (5.0, 0.0, -20.0)
    target.resend_if_stalled()
    assert len(sent) == 1  # the progress check restarted the second
    clock.t_s += 0.6
    where["now"] = (5.02, 0.0, -20.0)  # 2 cm in 1.1 s: stalled
    target.resend_if_stalled()
    assert len(sent) == 2


def test_a_target_reached_is_not_re_sent(monkeypatch):
    target, sent, _, clock = make(monkeypatch, (9.8, 0.0, -20.0))
    target.setpoint = (10.0, 0.0, -20.0, 0.0)
    target.send()
    for _ in range(3):
        clock.t_s += 1.5
        target.resend_if_stalled()
    assert len(sent) == 1
    assert math.isclose(target.distance_m(), 0.2)  # within 0.3 m: there
