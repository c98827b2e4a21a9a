"""``uavsense fly``: missions flown on stub vehicles over loopback MAVLink."""

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from autonomy.lattice import Pose
from lattice_sim.stub_vehicle.kinematics import Limits
from mavlink_bridge.frames import Anchor
from mavlink_bridge.logs.track import read_track
from missions.build import build_world
from missions.cli import main
from missions.config import load_mission

MISSION = """
[mission]
name = "fly-test"
steps = {steps}
seed = 3

[planner]
kind = "ig"

[team]
uavs = {uavs}
sharing = "{sharing}"

[vehicle]
speedup = 40
"""


def mission(tmp_path: Path, *, steps: int = 4, uavs: int = 1, sharing: str = "none") -> Path:
    path = tmp_path / "mission.toml"
    path.write_text(MISSION.format(steps=steps, uavs=uavs, sharing=sharing), encoding="utf-8")
    return path


def rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def run_cli(*args: str) -> int:
    return main([str(a) for a in args])


@pytest.mark.parametrize(
    ("backend", "flavour"),
    [("mavsdk", "px4"), ("mavsdk", "ardupilot"), ("pymavlink", "px4"), ("pymavlink", "ardupilot")],
)
def test_each_backend_and_flavour_flies_a_mission_to_the_planned_poses(backend, flavour, tmp_path):
    cfg_path = mission(tmp_path, steps=4)
    out = tmp_path / "run"
    code = run_cli(
        "fly", cfg_path, "--backend", backend, "--set", f"vehicle.stub_flavour='{flavour}'",
        "--out", out, "--no-plots",
    )  # fmt: skip
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 4 and summary["interrupted"] is False
    assert summary["flight"]["aborted"] is False and summary["flight"]["backend"] == backend
    lattice = build_world(load_mission(cfg_path)).lattice
    planned = rows(out / "trajectory.csv")
    flown = rows(out / "flight.csv")
    assert len(planned) == len(flown) == 5
    for p, f in zip(planned, flown, strict=True):
        pose = Pose(int(p["north_index"]), int(p["east_index"]), int(p["level"]))
        target = lattice.to_metres(pose)
        assert [float(f[k]) for k in ("target_north_m", "target_east_m", "target_altitude_m")] == (
            pytest.approx(list(target))
        )
        measured = [float(f[k]) for k in ("north_m", "east_m", "altitude_m")]
        assert math.dist(measured, target) <= 1e-3  # vehicle.stub_arrival_tolerance_m
        # The photo was taken from the measured pose (trajectory.csv holds it).
        assert [float(p[k]) for k in ("north_m", "east_m", "altitude_m")] == measured
    track = read_track(out / "flight_0.tlog")
    assert track.system == 1 and track.alt_rel_m.max() > 5.0
    assert summary["flight"]["bridge_overhead_ms"]["max"] < 1000.0


def test_four_uavs_with_belief_merging_fly_and_log_each_vehicle(tmp_path):
    out = tmp_path / "run"
    code = run_cli("fly", mission(tmp_path, steps=3, uavs=4, sharing="bm"), "--out", out,
                   "--backend", "pymavlink")  # fmt: skip
    assert code == 0
    for name in (
        "config.resolved.toml", "metrics.csv", "trajectory.csv", "flight.csv", "summary.json",
        "belief_final.npz", "belief_final.png", "entropy.png", "mse.png", "altitude.png",
        "coverage.png", "trajectory3d.png", "ground_truth.png", "bridge.log",
    ):  # fmt: skip
        assert (out / name).is_file(), name
    metrics = rows(out / "metrics.csv")
    assert len(metrics) == 4 * 5  # (steps + 1) x (4 UAVs + the team row)
    assert len([r for r in metrics if r["uav"] == "-1"]) == 4
    flown = rows(out / "flight.csv")
    # Belief merging: a map knows cells its own camera never saw.
    world = build_world(load_mission(out / "config.resolved.toml"))
    observed = np.load(out / "belief_final.npz")["observed"]
    learnt = 0
    for uav in range(4):
        own = np.zeros_like(observed[uav])
        for r in (r for r in flown if r["uav"] == str(uav)):
            rs, cs = world.camera.footprint(
                float(r["north_m"]), float(r["east_m"]), float(r["altitude_m"])
            )
            own[rs, cs] = True
        learnt += int(np.count_nonzero(observed[uav] & ~own))
    assert learnt > 0
    for uav in range(4):
        track = read_track(out / f"flight_{uav}.tlog")
        assert track.system == uav + 1  # each log holds its own vehicle
        last = [r for r in flown if r["uav"] == str(uav)][-1]
        # The vehicle's own GLOBAL_POSITION_INT passed where the flight log says it arrived.
        d_lat = abs(track.lat_deg - float(last["lat_deg"]))
        d_lon = abs(track.lon_deg - float(last["lon_deg"]))
        assert (d_lat + d_lon).min() < 3e-7
    summary = json.loads((out / "summary.json").read_text())
    assert summary["uavs"] == 4 and len(summary["flight"]["vehicles"]) == 4


@pytest.mark.parametrize(("uavs", "sharing"), [(1, "none"), (2, "bs")])
def test_fly_on_noiseless_stubs_makes_the_same_decisions_as_sim(uavs, sharing, tmp_path):
    cfg_path = mission(tmp_path, steps=12, uavs=uavs, sharing=sharing)
    assert run_cli("sim", cfg_path, "--out", tmp_path / "sim", "--no-plots") == 0
    assert run_cli("fly", cfg_path, "--out", tmp_path / "fly", "--no-plots") == 0
    sim, fly = rows(tmp_path / "sim" / "trajectory.csv"), rows(tmp_path / "fly" / "trajectory.csv")
    assert len(sim) == len(fly) == (12 + 1) * uavs
    key = ("step", "uav", "north_index", "east_index", "level")
    assert [tuple(r[k] for k in key) for r in fly] == [tuple(r[k] for k in key) for r in sim]
    for a, b in zip(rows(tmp_path / "sim" / "metrics.csv"), rows(tmp_path / "fly" / "metrics.csv"),
                    strict=True):  # fmt: skip
        assert float(b["entropy"]) == pytest.approx(float(a["entropy"]), rel=1e-8)
        assert float(b["mse"]) == pytest.approx(float(a["mse"]), rel=1e-6, abs=1e-9)


def test_a_url_with_nothing_behind_it_fails_fast_with_the_port_hint(
    tmp_path, capsys, free_udp_port
):
    port = free_udp_port()
    t0 = time.monotonic()
    code = run_cli(
        "fly", mission(tmp_path), "--vehicle", f"udpin://127.0.0.1:{port}", "--out",
        tmp_path / "run", "--set", "vehicle.connect_timeout_s=1.5", "--no-plots",
    )  # fmt: skip
    assert code == 2 and time.monotonic() - t0 < 10.0
    err = capsys.readouterr().err
    assert f"udpin://127.0.0.1:{port}" in err and "no autopilot heartbeat" in err
    assert "14540" in err  # the port-layout hint
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["flight"]["aborted"] is True


def test_one_url_per_uav_is_required(tmp_path, capsys):
    code = run_cli("fly", mission(tmp_path, uavs=2), "--vehicle", "udpin://127.0.0.1:14599")
    assert code == 2
    assert "team.uavs" in capsys.readouterr().err


def test_fly_fences_the_field_before_arming(tmp_path, with_stub):
    stub, url = with_stub(speedup=20.0)
    try:
        code = run_cli("fly", mission(tmp_path, steps=2), "--vehicle", url, "--out",
                       tmp_path / "run", "--no-plots")  # fmt: skip
        fence = list(stub.missions.lists[1])
    finally:
        stub.stop()
    assert code == 0
    cfg = load_mission(tmp_path / "run" / "config.resolved.toml")
    assert cfg.vehicle.geofence_margin_m == 10.0
    anchor = (cfg.field.origin_lat_deg, cfg.field.origin_lon_deg, cfg.field.origin_alt_amsl_m)
    corners = [(-10.0, -10.0), (60.0, -10.0), (60.0, 60.0), (-10.0, 60.0)]
    expected = [Anchor(*anchor).to_geodetic(n, e, 0.0)[:2] for n, e in corners]
    got = [d for it in fence for d in (it.x / 1e7, it.y / 1e7)]
    assert got == pytest.approx([d for v in expected for d in v], abs=1e-7)


def test_a_refused_arming_stops_the_mission_with_the_vehicles_words(tmp_path, capsys, with_stub):
    stub, url = with_stub(speedup=20.0, arm_refusal="PreArm: Compass not calibrated")
    try:
        code = run_cli(
            "fly", mission(tmp_path), "--vehicle", url, "--backend", "pymavlink", "--out",
            tmp_path / "run", "--set", "vehicle.arm_timeout_s=1.0", "--no-plots",
        )  # fmt: skip
    finally:
        stub.stop()
    assert code == 2
    err = capsys.readouterr().err
    assert "ARM rejected" in err and "Compass not calibrated" in err
    assert not stub.armed


def test_a_vehicle_away_from_the_field_is_refused_before_arming(tmp_path, capsys, with_stub):
    stub, url = with_stub(speedup=20.0)  # at PX4 SITL's home
    try:
        code = run_cli(
            "fly", mission(tmp_path), "--vehicle", url, "--out", tmp_path / "run",
            "--set", "field.origin_lat_deg=47.5", "--no-plots",
        )  # fmt: skip
    finally:
        stub.stop()
    assert code == 2
    assert "field.origin" in capsys.readouterr().err
    assert not any(t.startswith("Armed") for t in stub.statustexts)


def test_a_failsafe_mid_mission_aborts_and_leaves_that_vehicle_to_its_failsafe(
    tmp_path, capsys, with_stub
):
    # A battery for 40 s of flight: the stub returns home on its own mid-mission.
    stub, url = with_stub(speedup=20.0, limits=Limits(battery_endurance_s=40.0))
    try:
        code = run_cli(
            "fly", mission(tmp_path, steps=300), "--vehicle", url, "--out", tmp_path / "run",
            "--no-plots",
        )  # fmt: skip
        mode = stub.mode
    finally:
        stub.stop()
    assert code == 2
    err = capsys.readouterr().err
    assert "switched to RTL" in err and "left in RTL" in err
    assert mode in ("RTL", "LAND")
    done = rows(tmp_path / "run" / "metrics.csv")
    assert 1 < len(done) < 301  # the steps flown are kept


@pytest.mark.parametrize(
    ("on_abort", "expected", "signum"),
    [
        ("rtl", "RTL", signal.SIGINT),
        ("hold", "HOLD", signal.SIGINT),
        ("rtl", "RTL", signal.SIGTERM),
    ],
    ids=["ctrl-c-rtl", "ctrl-c-hold", "sigterm-rtl"],
)
def test_ctrl_c_or_sigterm_mid_mission_sends_the_vehicle_home_and_keeps_the_outputs(
    on_abort, expected, signum, tmp_path, with_stub
):
    stub, url = with_stub(speedup=5.0)
    out = tmp_path / "run"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "missions.cli", "fly", str(mission(tmp_path, steps=300)),
         "--vehicle", url, "--backend", "pymavlink", "--out", str(out), "--no-plots",
         "--set", f"vehicle.on_abort='{on_abort}'"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if (out / "metrics.csv").is_file() and len(rows(out / "metrics.csv")) >= 4:
                break
            time.sleep(0.1)
        else:
            pytest.fail("the mission did not start")
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=20)
        mode, armed, texts = stub.mode, stub.armed, list(stub.statustexts)
    finally:
        if proc.poll() is None:
            proc.kill()
        stub.stop()
    assert proc.returncode == 130, err.decode()
    # The last mode it was sent to: on its way home (or landing there), or hovering.
    assert [t for t in texts if t.startswith("Mode")][-2:] in (
        [f"Mode {expected}"],
        ["Mode OFFBOARD", f"Mode {expected}"],
        [f"Mode {expected}", "Mode LAND: returned"],
    )
    assert armed and mode in (expected, "LAND")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True
    assert summary["flight"]["vehicles"] == [f"UAV 0: {expected}, armed"]
    assert len(rows(out / "metrics.csv")) == summary["steps"] + 1
    assert read_track(out / "flight_0.tlog").system == 1
