"""Failsafe precedence and timing, and the auto-disarm timer, on their own."""

import numpy as np

from lattice_sim.stub_vehicle.failsafes import (
    PREFLIGHT_DISARM_S,
    AutoDisarm,
    Failsafe,
    Failsafes,
    idle_on_ground,
)
from lattice_sim.stub_vehicle.flavours import Behaviour


def inside():
    return False


def test_nothing_happens_until_a_ground_station_was_heard():
    fs = Failsafes(low_battery=0.2, gcs_timeout_s=5.0, gcs_rtl_after_s=10.0)
    assert fs.check(1000.0, 1.0, inside) is None
    fs.gcs_heartbeat(1000.0)
    assert fs.check(1005.0, 1.0, inside) is None
    hold = fs.check(1005.1, 1.0, inside)
    assert (hold.failsafe, hold.behaviour) == (Failsafe.LINK_HOLD, Behaviour.HOLD)
    assert hold.text == "Failsafe: ground station lost, holding"
    assert fs.check(1015.0, 1.0, inside) is None  # holding for 9.9 s
    rtl = fs.check(1015.2, 1.0, inside)
    assert (rtl.failsafe, rtl.behaviour) == (Failsafe.LINK_RTL, Behaviour.RTL)
    assert fs.check(1030.0, 1.0, inside) is None
    assert fs.gcs_heartbeat(1031.0) and fs.active is None
    assert not fs.gcs_heartbeat(1032.0)


def test_battery_then_fence_then_link_one_at_a_time():
    fs = Failsafes(low_battery=0.2, gcs_timeout_s=5.0, gcs_rtl_after_s=10.0)
    fs.gcs_heartbeat(0.0)
    asked = []

    def outside():
        asked.append(1)
        return True

    first = fs.check(100.0, 0.1, outside)
    assert first.failsafe is Failsafe.LOW_BATTERY and first.behaviour is Behaviour.RTL
    assert asked == []  # the fence is not even looked at
    assert fs.check(200.0, 0.1, outside) is None  # a return never ends
    assert not fs.gcs_heartbeat(300.0)

    fence = Failsafes(low_battery=0.2, gcs_timeout_s=5.0, gcs_rtl_after_s=10.0)
    fence.gcs_heartbeat(0.0)
    action = fence.check(100.0, 1.0, outside)
    assert action.failsafe is Failsafe.GEOFENCE
    assert action.text == "Failsafe: geofence breached, returning"


def test_auto_disarm_after_landing_or_a_take_off_that_never_came():
    timer = AutoDisarm()
    assert not timer.due(0.0, True, True, lambda: 2.0)  # touch-down starts the clock
    assert not timer.due(2.0, True, True, lambda: 2.0)
    assert timer.due(2.01, True, True, lambda: 2.0)
    assert not timer.due(3.0, False, True, lambda: 2.0)  # not idle: the clock stops
    assert not timer.due(4.0, True, False, lambda: 2.0)
    assert not timer.due(4.0 + PREFLIGHT_DISARM_S, True, False, lambda: 2.0)
    assert timer.due(4.01 + PREFLIGHT_DISARM_S, True, False, lambda: 2.0)


def test_idle_on_ground_only_when_down_and_not_about_to_climb():
    down, up = np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, -5.0])  # NED
    assert idle_on_ground(True, Behaviour.LAND, None)
    assert idle_on_ground(True, Behaviour.HOLD, down)
    assert idle_on_ground(True, Behaviour.GUIDED, down)
    assert not idle_on_ground(True, Behaviour.GUIDED, up)  # about to take off
    assert not idle_on_ground(True, Behaviour.HOLD, None)
    assert not idle_on_ground(True, Behaviour.MISSION, down)
    assert not idle_on_ground(False, Behaviour.LAND, down)  # still in the air
