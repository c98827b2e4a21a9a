"""Home, the local origin and the field frame, from reports handed over without a link."""

import math

import pytest

from mavlink_bridge import frames
from mavlink_bridge.errors import FieldFrameUnknown
from mavlink_bridge.field_frame import HOME_WAIT_S, FieldFrame, Sample
from mavlink_bridge.frames import Anchor

ZURICH = Anchor(47.397742, 8.545594, 488.0)
URL = "udpin://127.0.0.1:14540"


class Clock:
    def __init__(self) -> None:
        self.t_s = 50.0

    def __call__(self) -> float:
        return self.t_s


def make(anchor=None):
    """A frame, the notes it said, and its clock."""
    said: list[str] = []
    clock = Clock()
    return FieldFrame(URL, anchor=anchor, say=said.append, clock=clock), said, clock


def report(frame, *, flavour="px4", in_flight=False, **heard):
    nothing = dict(home=None, home_local_ned_m=None, origin=None, position=None, local_ned_m=None)
    frame.update(flavour=flavour, in_flight=in_flight, **{**nothing, **heard})


def sample(local_ned_m=(1.0, 2.0, -3.0), time_s=7.0, **kw):
    values = dict(lat_deg=math.nan, lon_deg=math.nan, alt_amsl_m=math.nan, yaw_deg=90.0)
    return Sample(time_s, local_ned_m, **{**values, **kw}, speed_m_s=0.5)


def test_anchor_at_the_origin_converts_without_geodesy(monkeypatch):
    frame, _, _ = make()
    report(frame, origin=ZURICH, home=ZURICH)
    frame.adopt_home()

    def no_geodesy(*args):
        raise AssertionError("the fast path must not call pymap3d")

    monkeypatch.setattr(frames.pymap3d, "ned2geodetic", no_geodesy)
    monkeypatch.setattr(frames.pymap3d, "geodetic2ned", no_geodesy)
    assert frame.field_to_local(12.5, -9.375, 21.650635) == (12.5, -9.375, -21.650635)
    assert frame.local_to_field(12.5, -9.375, -21.650635) == (12.5, -9.375, 21.650635)


def test_anchor_away_from_the_origin_goes_through_geodesy():
    origin = Anchor(*ZURICH.to_geodetic(100.0, 50.0, 2.0))  # 2 m above the field's corner
    frame, _, _ = make(anchor=ZURICH)
    report(frame, origin=origin, home=origin)
    frame.adopt_home()
    assert frame.anchor == ZURICH  # the mission's anchor stays
    # The corner is 112 m from the origin: 2 mm further down from its tangent plane.
    assert frame.field_to_local(0.0, 0.0, 0.0) == pytest.approx((-100.0, -50.0, 2.0), abs=3e-3)
    local = frame.field_to_local(12.5, -9.375, 21.650635)
    assert frame.local_to_field(*local) == pytest.approx((12.5, -9.375, 21.650635), abs=1e-6)
    pose = frame.pose(sample(local_ned_m=local), armed=True, mode="OFFBOARD")
    assert (pose.north_m, pose.east_m, pose.up_m) == pytest.approx((12.5, -9.375, 21.650635))
    assert (pose.lat_deg, pose.lon_deg, pose.alt_amsl_m) == pytest.approx(
        ZURICH.to_geodetic(12.5, -9.375, 21.650635), abs=1e-9
    )
    assert pose.alt_rel_m == pytest.approx(pose.alt_amsl_m - origin.alt_amsl_m)
    assert (pose.armed, pose.mode, pose.yaw_deg, pose.speed_m_s) == (True, "OFFBOARD", 90.0, 0.5)


def test_px4_origin_is_home_moved_back_by_homes_local_position():
    frame, said, _ = make()
    report(frame, home=ZURICH, home_local_ned_m=(3.0, -4.0, -1.5))
    assert frame.home == ZURICH
    assert frame.origin == Anchor(*ZURICH.to_geodetic(-3.0, 4.0, -1.5))
    # Home is where its local position says, seen from that origin.
    lat, lon, alt = frame.origin.to_geodetic(3.0, -4.0, 1.5)
    assert (lat, lon) == pytest.approx((ZURICH.lat_deg, ZURICH.lon_deg), abs=1e-9)
    assert alt == pytest.approx(ZURICH.alt_amsl_m, abs=1e-5)  # 4 µm of curvature at 5 m
    assert frame.missing() == [] and said == []


def test_ardupilot_zeros_and_unknown_local_positions_say_nothing_of_the_origin():
    frame, _, _ = make()
    report(frame, flavour="ardupilot", home=ZURICH, home_local_ned_m=(0.0, 0.0, 0.0))
    assert frame.home == ZURICH and frame.origin is None
    report(frame, flavour="px4", home=ZURICH, home_local_ned_m=(math.nan, 0.0, 0.0))
    assert frame.origin is None
    assert frame.missing() == ["GPS_GLOBAL_ORIGIN (the local frame's origin; asked for)"]
    with pytest.raises(FieldFrameUnknown) as info:
        frame.field_to_local(0.0, 0.0, 0.0)
    assert info.value.url == URL and info.value.hint == "call wait_ready() first"
    assert str(info.value) == f"{URL}: no home or local origin yet; call wait_ready() first"


def test_without_home_and_origin_both_come_from_the_position_after_the_wait_and_say_so():
    frame, said, clock = make()
    position, local = Anchor(47.3978, 8.5457, 490.0), (1.0, 2.0, -3.0)
    frame.position_seen()
    clock.t_s += HOME_WAIT_S  # not yet: strictly after the wait
    report(frame, flavour="ardupilot", position=position, local_ned_m=local)
    assert (frame.home, frame.origin) == (None, None) and said == []
    assert frame.missing() == [
        "HOME_POSITION (asked with REQUEST_MESSAGE and GET_HOME_POSITION)",
        "GPS_GLOBAL_ORIGIN (the local frame's origin; asked for)",
    ]
    clock.t_s += 0.01
    report(frame, flavour="ardupilot", position=None, local_ned_m=local)
    assert (frame.home, frame.origin) == (None, None)  # nothing to fall back on
    report(frame, flavour="ardupilot", position=position, local_ned_m=local)
    assert frame.home == position
    assert frame.origin == Anchor(*position.to_geodetic(-1.0, -2.0, -3.0))
    assert said == [
        "bridge: no HOME_POSITION, home is the position at connect",
        "bridge: no GPS_GLOBAL_ORIGIN, local origin taken from the position",
    ]
    report(frame, flavour="ardupilot", position=Anchor(47.0, 8.0, 400.0), local_ned_m=local)
    assert frame.home == position and len(said) == 2  # taken once


def test_the_wait_counts_from_the_first_position():
    frame, said, clock = make()
    report(frame, position=ZURICH, local_ned_m=(0.0, 0.0, 0.0))
    clock.t_s += 10 * HOME_WAIT_S  # no position seen yet: no waiting done
    report(frame, position=ZURICH, local_ned_m=(0.0, 0.0, 0.0))
    assert frame.home is None and said == []
    frame.position_seen()
    clock.t_s += 0.5
    frame.position_seen()  # later positions do not restart the wait
    clock.t_s += HOME_WAIT_S - 0.4
    report(frame, position=ZURICH, local_ned_m=(0.0, 0.0, 0.0))
    assert frame.home == ZURICH


def test_gps_global_origin_prevails_over_every_inference():
    origin = Anchor(*ZURICH.to_geodetic(-20.0, 10.0, -1.0))
    frame, said, clock = make()
    report(frame, home=ZURICH, home_local_ned_m=(3.0, -4.0, -1.5))
    assert frame.origin != origin
    report(frame, home=ZURICH, home_local_ned_m=(3.0, -4.0, -1.5), origin=origin)
    assert frame.origin == origin
    frame.position_seen()
    clock.t_s += 2 * HOME_WAIT_S
    # Later reports without it (MAVSDK's home alone, a new HOME_POSITION after arming)
    # and the wait's fallback leave it alone.
    report(frame, home=Anchor(47.0, 8.0, 500.0), home_local_ned_m=(9.0, 9.0, 9.0),
           position=ZURICH, local_ned_m=(5.0, 5.0, 5.0))  # fmt: skip
    assert frame.origin == origin and frame.home == Anchor(47.0, 8.0, 500.0)
    assert said == []


def test_an_origin_that_moves_in_flight_is_noted():
    first, second = ZURICH, Anchor(*ZURICH.to_geodetic(1.0, 0.0, 0.0))
    frame, said, _ = make()
    report(frame, origin=first)
    report(frame, origin=second)  # on the ground: nothing to say
    assert frame.origin == second and said == []
    report(frame, origin=first, in_flight=True)
    assert frame.origin == first
    assert said == ["bridge: the vehicle's local origin moved; targets follow it"]


def test_home_is_the_anchor_only_without_a_given_one():
    home = Anchor(*ZURICH.to_geodetic(30.0, 30.0, 0.0))
    given, _, _ = make(anchor=ZURICH)
    default, _, _ = make()
    for frame in (given, default):
        assert frame.pose(sample(), armed=False, mode="HOLD") is None  # no home yet
        report(frame, home=home, origin=home)
        frame.adopt_home()
    assert (given.anchor, default.anchor) == (ZURICH, home)
    assert default.field_anchor() == home


def test_a_pose_is_converted_once_per_sample_and_frame(monkeypatch):
    frame, _, _ = make(anchor=ZURICH)
    origin = Anchor(*ZURICH.to_geodetic(5.0, 5.0, 0.0))
    report(frame, home=origin, origin=origin)
    calls = []
    real = frames.pymap3d.ned2geodetic
    monkeypatch.setattr(frames.pymap3d, "ned2geodetic", lambda *a: calls.append(a) or real(*a))
    first = frame.pose(sample(), armed=True, mode="OFFBOARD")
    n = len(calls)
    assert n > 0
    assert frame.pose(sample(), armed=True, mode="OFFBOARD") is first  # equal sample
    assert len(calls) == n
    moved = frame.pose(sample(local_ned_m=(1.0, 2.0, -4.0), time_s=7.1), armed=True,
                       mode="OFFBOARD")  # fmt: skip
    assert moved is not first and moved.up_m == pytest.approx(first.up_m + 1.0, abs=1e-6)
    assert len(calls) == 2 * n
    landed = frame.pose(sample(local_ned_m=(1.0, 2.0, -4.0), time_s=7.1), armed=True,
                        mode="LAND")  # fmt: skip
    assert landed.mode == "LAND" and landed.up_m == moved.up_m


def test_without_a_local_position_the_pose_comes_from_the_global_one():
    frame, _, _ = make()
    report(frame, home=ZURICH)  # no origin: only the global position can say
    frame.adopt_home()
    lat, lon, amsl = ZURICH.to_geodetic(-3.0, 4.0, 12.0)
    pose = frame.pose(sample(None, lat_deg=lat, lon_deg=lon, alt_amsl_m=amsl), armed=True,
                      mode="GUIDED")  # fmt: skip
    assert (pose.north_m, pose.east_m, pose.up_m) == pytest.approx((-3.0, 4.0, 12.0), abs=1e-6)
    assert pose.alt_rel_m == pytest.approx(12.0, abs=1e-5)  # 2 µm of curvature at 5 m
