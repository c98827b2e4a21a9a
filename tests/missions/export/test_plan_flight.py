"""An exported mission flown by the bundled stub vehicle in AUTO, over UDP.

A sweep's ``.plan`` (PX4) and ``.waypoints`` (ArduPilot) are uploaded with the MAVLink
mission protocol (MISSION_COUNT, MISSION_REQUEST_INT, MISSION_ITEM_INT, MISSION_ACK),
the vehicle is armed and put in its mission mode, and it must report every item
reached, in order, having been within the acceptance radius of every waypoint, before
the last item sends it home.
"""

import json
import math
import time

import pymap3d
import pytest

from lattice_sim.stub_vehicle.config import StubConfig
from lattice_sim.stub_vehicle.vehicle import StubVehicle
from mavlink_bridge.dialect import mav
from mavlink_bridge.modes import lookup_mode, mode_request
from missions.export.mp_waypoints import read_waypoints
from missions.export.writer import export_run
from tests.lattice_sim.stub_vehicle.conftest import GroundStation

SPEEDUP = 20.0  # the sweep is ~20 s of vehicle time: about a second of wall time


def _upload(gcs, items):
    """The client side of a mission upload: ``items`` are MISSION_ITEM_INT fields
    ``(frame, command, autocontinue, p1, p2, p3, p4, x, y, z)``; the MISSION_ACK's
    result."""
    gcs.latest.pop((1, "MISSION_ACK"), None)
    gcs.link.mav.mission_count_send(1, 1, len(items), mav.MAV_MISSION_TYPE_MISSION)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        gcs.latest.pop((1, "MISSION_REQUEST_INT"), None)
        if gcs.pump(0.5, lambda: gcs.get("MISSION_REQUEST_INT") or gcs.get("MISSION_ACK")):
            if gcs.get("MISSION_ACK") is not None:
                return gcs.get("MISSION_ACK").type
            seq = gcs.get("MISSION_REQUEST_INT").seq
            frame, command, auto, *params, x, y, z = items[seq]
            gcs.link.mav.mission_item_int_send(1, 1, seq, frame, command, 0, auto, *params,
                                               x, y, z, mav.MAV_MISSION_TYPE_MISSION)  # fmt: skip
    raise TimeoutError("mission upload did not finish")


def _fly(flavour, home, items, waypoints, radius_m):
    """Fly ``items`` on a stub at ``home``; ``waypoints`` maps each item's seq to its
    ``(lat_deg, lon_deg, alt_rel_m)``. Returns the seqs reached, in order, and the
    closest each waypoint was approached (m)."""
    from missions.stubs import free_udp_port

    port = free_udp_port()
    gcs = GroundStation(port)
    lat, lon, alt = home
    config = StubConfig(flavour=flavour, speedup=SPEEDUP, connect=(f"udpout:127.0.0.1:{port}",),
                        home_lat_deg=lat, home_lon_deg=lon, home_alt_amsl_m=alt)  # fmt: skip
    stub = StubVehicle(config).start()
    try:
        assert gcs.pump(5, lambda: gcs.get("HEARTBEAT"))
        assert _upload(gcs, items) == mav.MAV_MISSION_ACCEPTED
        assert gcs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
        (p1, p2, p3), _ = mode_request(flavour, "MISSION" if flavour == "px4" else "AUTO", True)
        assert gcs.command(mav.MAV_CMD_DO_SET_MODE, p1, p2, p3) == mav.MAV_RESULT_ACCEPTED
        reached: list[int] = []
        closest = dict.fromkeys(waypoints, math.inf)
        rtl = "RTL"

        def watch():
            msg = gcs.get("MISSION_ITEM_REACHED")
            if msg is not None and (not reached or reached[-1] != msg.seq):
                reached.append(msg.seq)
            gp = gcs.get("GLOBAL_POSITION_INT")
            if gp is not None:
                for seq, (la, lo, rel) in waypoints.items():
                    here = (gp.lat / 1e7, gp.lon / 1e7, gp.relative_alt / 1000.0)
                    n, e, d = pymap3d.geodetic2ned(*here, la, lo, rel)
                    closest[seq] = min(closest[seq], math.sqrt(n * n + e * e + d * d))
            hb = gcs.get("HEARTBEAT")
            return hb is not None and lookup_mode(flavour, hb.custom_mode) == rtl

        assert gcs.pump(15, watch), f"never switched to RTL; reached {reached}"
        return reached, closest
    finally:
        stub.stop()
        gcs.close()


def _int_item(frame, command, auto, params):
    p1, p2, p3, p4, lat, lon, alt = (math.nan if v is None else v for v in params)
    return (frame, command, int(auto), p1, p2, p3, p4, round(lat * 1e7), round(lon * 1e7), alt)


@pytest.fixture(scope="module")
def exported(sim_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("flight")
    export_run(sim_run(), out, ["plan", "waypoints"])
    return out


def test_px4_flies_the_exported_plan_through_every_waypoint(exported):
    plan = json.loads((exported / "uav0.plan").read_text())["mission"]
    items = [_int_item(it["frame"], it["command"], it["autoContinue"], it["params"])
             for it in plan["items"]]  # fmt: skip
    waypoints = {seq: tuple(it["params"][4:]) for seq, it in enumerate(plan["items"])
                 if it["command"] == mav.MAV_CMD_NAV_WAYPOINT}  # fmt: skip
    radius_m = plan["items"][1]["params"][1]
    reached, closest = _fly("px4", plan["plannedHomePosition"], items, waypoints, radius_m)
    # Take-off and the nine waypoints reported in order; the last item is the RTL.
    assert reached == list(range(len(items) - 1))
    assert all(d < radius_m for d in closest.values()), closest


def test_ardupilot_flies_the_exported_waypoints_after_its_home_item(exported):
    f = read_waypoints(exported / "uav0.waypoints")
    lines = (exported / "uav0.waypoints").read_text().splitlines()[1:]
    rows = [line.split("\t") for line in lines]
    items = [_int_item(int(r[2]), int(r[3]), r[11] == "1", [float(v) for v in r[4:11]])
             for r in rows]  # fmt: skip
    waypoints = {seq: (it.lat_deg, it.lon_deg, it.alt_m) for seq, it in
                 enumerate(f.items, start=1) if it.command == mav.MAV_CMD_NAV_WAYPOINT}  # fmt: skip
    home = (f.home.lat_deg, f.home.lon_deg, f.home.alt_amsl_m)
    reached, closest = _fly("ardupilot", home, items, waypoints, f.items[1].param2)
    # Item 0 is home, never flown; from 1 (the take-off) to the last waypoint.
    assert reached == list(range(1, len(items) - 1))
    assert all(d < f.items[1].param2 for d in closest.values()), closest
