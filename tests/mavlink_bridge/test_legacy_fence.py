"""ArduPilot's pre-4.0 fence (FENCE_POINT, FENCE_TOTAL) and the parameters it needs,
against a scripted vehicle."""

import asyncio

import pytest

from mavlink_bridge import legacy_fence, params
from mavlink_bridge.dialect import mav
from mavlink_bridge.errors import MissionUploadError
from mavlink_bridge.legacy_fence import LegacyFence, legacy_points
from mavlink_bridge.params import ParamError, Params

URL = "tcp:127.0.0.1:5760"
SQUARE = [(47.3977, 8.5455), (47.3983, 8.5455), (47.3983, 8.5463), (47.3977, 8.5463)]


class Vehicle:
    """A link's ``mav`` over an ArduPilot 3.5 that keeps parameters and fence points."""

    def __init__(self, *, params=None, shift_deg=0.0, silent_params=()):
        self.mav = self
        self.params = {"FENCE_ACTION": 1.0, "FENCE_TOTAL": 0.0} if params is None else params
        self.points, self.shift_deg, self.silent = {}, shift_deg, set(silent_params)
        self.log = []
        self.p = Params(self, URL, system_id=lambda: 1, check_link=lambda: None)
        self.fence = LegacyFence(self, URL, self.p, system_id=lambda: 1, check_link=lambda: None)

    def _answer(self, handler, msg):
        asyncio.get_running_loop().call_soon(handler, msg)

    def _value(self, name):
        return mav.MAVLink_param_value_message(name.encode(), self.params[name], 9, 1, 0)

    def param_request_read_send(self, system, comp, name, index):
        name = name.decode()
        self.log.append(("read", name))
        if name in self.params and name not in self.silent:
            self._answer(self.p.on_message, self._value(name))

    def param_set_send(self, system, comp, name, value, kind):
        name = name.decode()
        self.log.append(("set", name, value))
        if name in self.params and name not in self.silent:
            self.params[name] = value
            self._answer(self.p.on_message, self._value(name))

    def fence_point_send(self, system, comp, idx, count, lat, lng):
        self.log.append(("point", idx, count))
        if count == self.params["FENCE_TOTAL"]:
            self.points[idx] = (lat + self.shift_deg, lng)

    def fence_fetch_point_send(self, system, comp, idx):
        if idx in self.points:
            lat, lng = self.points[idx]
            total = int(self.params["FENCE_TOTAL"])
            self._answer(
                self.fence.on_message, mav.MAVLink_fence_point_message(1, 1, idx, total, lat, lng)
            )


def test_the_points_are_return_point_vertices_and_closing_point():
    points = legacy_points(SQUARE)
    assert points[0] == pytest.approx((47.398, 8.5459))
    assert points[1:-1] == SQUARE and points[-1] == SQUARE[0]


def test_an_upload_writes_every_point_reads_it_back_and_restores_the_action():
    v = Vehicle()
    asyncio.run(v.fence.upload(SQUARE))
    assert v.params == {"FENCE_ACTION": 1.0, "FENCE_TOTAL": 6.0}
    assert sorted(v.points) == list(range(6))
    assert [v.points[i] for i in range(1, 5)] == SQUARE  # floats here; float32 on the wire
    sets = [entry for entry in v.log if entry[0] == "set"]
    # No breach reaction while the polygon is half written.
    assert sets == [
        ("set", "FENCE_ACTION", 0),
        ("set", "FENCE_TOTAL", 6),
        ("set", "FENCE_ACTION", 1.0),
    ]
    assert asyncio.run(_fetch(v, 2)) == pytest.approx(SQUARE[1])


async def _fetch(v, idx):
    return await v.fence.fetch(idx)


def test_a_point_stored_elsewhere_fails_and_the_action_is_still_restored():
    v = Vehicle(shift_deg=1e-3)
    with pytest.raises(MissionUploadError, match="point 0 stored as"):
        asyncio.run(v.fence.upload(SQUARE))
    assert v.params["FENCE_ACTION"] == 1.0


def test_firmware_without_fence_parameters_is_an_upload_error(monkeypatch):
    monkeypatch.setattr(params, "_ANSWER_TIMEOUT_S", 0.01)
    v = Vehicle(params={})
    with pytest.raises(MissionUploadError) as info:
        asyncio.run(v.fence.upload(SQUARE))
    assert "FENCE_ACTION" in info.value.reason and info.value.what == "legacy geofence"


def test_a_point_never_read_back_is_an_upload_error(monkeypatch):
    monkeypatch.setattr(legacy_fence, "_ANSWER_TIMEOUT_S", 0.01)
    v = Vehicle()
    v.fence_fetch_point_send = lambda *a: None
    with pytest.raises(MissionUploadError, match="no FENCE_POINT 0 read back"):
        asyncio.run(v.fence.upload(SQUARE))


def test_a_parameter_the_vehicle_keeps_otherwise_is_a_param_error():
    v = Vehicle()

    def stubborn(system, comp, name, value, kind):
        v._answer(v.p.on_message, v._value(name.decode()))  # echoes the old value

    v.param_set_send = stubborn
    with pytest.raises(ParamError, match="FENCE_TOTAL set to 6, the vehicle holds 0"):
        asyncio.run(v.p.set("FENCE_TOTAL", 6))


def test_an_unanswered_parameter_is_retried_then_a_param_error(monkeypatch):
    monkeypatch.setattr(params, "_ANSWER_TIMEOUT_S", 0.01)
    v = Vehicle(silent_params={"FENCE_TOTAL"})
    with pytest.raises(ParamError, match="no answer about parameter FENCE_TOTAL"):
        asyncio.run(v.p.get("FENCE_TOTAL"))
    assert v.log.count(("read", "FENCE_TOTAL")) == 4
    assert asyncio.run(v.p.get("FENCE_ACTION")) == 1.0
