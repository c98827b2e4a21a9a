"""The photo rules: markers, camera triggers, hovers, a fixed period."""

import math

import numpy as np
import pytest

from mavlink_bridge.frames import Anchor
from mavlink_bridge.logs import open_log
from mavlink_bridge.logs.records import CameraTrigger, PhotoMarker, VehicleSample
from missions.config import MissionError
from missions.replay.photos import ObserveRule, find_photos, parse_observe

NAN = math.nan


def _s(t, speed=0.0, up=20.0, armed=True, mode="GUIDED"):
    return VehicleSample(t, 1, 47.0, 8.0, 500.0 + up, up, None, (speed, 0.0, 0.0),
                         NAN, NAN, NAN, armed, mode, "test")  # fmt: skip


def _times(records, rule):
    return [p.time_s for p in find_photos(records, rule)]


def test_one_photo_per_hover_once_it_has_lasted_the_dwell():
    fast, slow = 5.0, 0.1
    speeds = [fast] * 5 + [slow] * 10 + [fast] * 5 + [slow] * 3  # 1 s hover, then 0.3 s
    records = [_s(k * 0.1, speed=v) for k, v in enumerate(speeds)]
    assert _times(records, ObserveRule("hover")) == pytest.approx([1.0])  # 0.5 s into it
    assert _times(records, ObserveRule("hover", dwell_s=0.2)) == pytest.approx([0.7, 2.2])
    assert _times(records, ObserveRule("hover", speed_m_s=10.0, dwell_s=0.5)) == [0.5]


def test_a_speed_estimate_crossing_the_threshold_in_a_hold_is_not_a_new_hover():
    # A 3 s hold whose speed estimate crosses 0.3 m/s for 0.2-0.4 s now and then (as
    # PX4's does): one photo; the move after it (faster for longer than the dwell)
    # ends the hover, and the next hold is the second photo.
    fast, slow, blip = 3.0, 0.1, 0.35
    hold = [slow] * 7 + [blip] * 2 + [slow] * 8 + [blip] * 4 + [slow] * 9
    speeds = [fast] * 5 + hold + [fast] * 6 + [slow] * 7
    records = [_s(k * 0.1, speed=v) for k, v in enumerate(speeds)]
    assert _times(records, ObserveRule("hover")) == pytest.approx([1.0, 4.6])
    # Before its photo, a crossing starts the dwell again: 0.5 s slow in a row.
    late = [slow] * 4 + [blip] + [slow] * 6
    records = [_s(k * 0.1, speed=v) for k, v in enumerate(late)]
    assert _times(records, ObserveRule("hover")) == pytest.approx([1.0])
    # Landing ends a hover at once: a photo of each flight.
    twice = [_s(k * 0.1) for k in range(8)] + [_s(0.8, up=0.2)]
    twice += [_s(1.0 + k * 0.1) for k in range(8)]
    assert _times(twice, ObserveRule("hover")) == pytest.approx([0.5, 1.5])


def test_no_hover_on_the_ground_while_landing_or_without_a_velocity():
    ground = [_s(k * 0.1, up=0.2) for k in range(20)]
    landing = [_s(k * 0.1, mode="LAND") for k in range(20)]
    disarmed = [_s(k * 0.1, armed=False) for k in range(20)]
    still = (NAN, NAN, NAN, True, "GUIDED", "test")
    no_velocity = [VehicleSample(k * 0.1, 1, 47.0, 8.0, 520.0, 20.0, None, None, *still)
                   for k in range(20)]  # fmt: skip
    for records in (ground, landing, disarmed, no_velocity):
        assert _times(records, ObserveRule("hover")) == []


def test_every_period_and_markers_and_camera_triggers():
    samples = [_s(k * 0.5) for k in range(9)]
    assert _times(samples, parse_observe("every:1.5")) == [0.0, 1.5, 3.0]
    marker = PhotoMarker(2.2, 1, 0, 1, 1.0, 2.0, 3.0, (0, 0, 1))
    trigger = CameraTrigger(2.4, NAN, NAN, NAN, 5)
    records = [*samples[:5], marker, trigger, *samples[5:]]
    (m,) = find_photos(records, ObserveRule("markers"))
    assert m.marker == marker
    (c,) = find_photos(records, ObserveRule("camera"))
    assert c.trigger == trigger and c.sample == samples[4]  # the latest sample before it


@pytest.mark.parametrize(
    ("text", "rule"),
    [
        ("markers", ObserveRule("markers")),
        ("camera", ObserveRule("camera")),
        ("hover", ObserveRule("hover")),
        ("hover:0.5", ObserveRule("hover", speed_m_s=0.5)),
        ("hover:0.5:2", ObserveRule("hover", speed_m_s=0.5, dwell_s=2.0)),
        ("every:2.5", ObserveRule("every", period_s=2.5)),
    ],
)
def test_observe_rules_parse(text, rule):
    assert parse_observe(text) == rule


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("sometimes", "must be one of markers, camera"),
        ("every", "must be one of"),
        ("every:x", "must be numbers"),
        ("hover:-1", "must be positive"),
        ("every:nan", "must be positive"),
        ("markers:3", "must be one of"),
    ],
)
def test_bad_observe_rules_say_what_is_allowed(text, says):
    with pytest.raises(MissionError, match=says):
        parse_observe(text)


def test_the_copter_surveys_ten_legs_are_found_by_hover_detection_in_both_logs(shipped_log):
    anchor = Anchor(40.19135, -8.41513, 60.0)
    ends = {}
    for name in ("arducopter-sitl-survey.tlog", "arducopter-sitl-survey.BIN"):
        photos = list(find_photos(open_log(shipped_log(name)).records(), ObserveRule("hover")))
        ends[name] = np.array([anchor.to_local(p.sample.lat_deg, p.sample.lon_deg,
                                               p.sample.alt_amsl_m) for p in photos])  # fmt: skip
    tlog, bin_ = ends.values()
    assert len(tlog) == len(bin_) == 11  # the climb's top, then the end of each leg
    legs = np.linalg.norm(np.diff(tlog[:, :2], axis=0), axis=1)
    assert len(legs) == 10 and legs.min() > 10.0  # ten legs, each a real move
    assert np.abs(tlog[:, 2] - 21.65).max() < 0.3  # all at the survey altitude
    assert np.abs(tlog - bin_).max() < 0.1  # the two logs agree on every hover
