"""A vehicle's link lost mid-mission: the team carries on, the gap is recorded, and the
vehicle rejoins or is left to its own failsafe (``vehicle.on_link_loss``).

Four in-process stubs; a thread watching ``flight.csv`` cuts one stub's link once the
mission is under way, as a radio that drops out would.
"""

import csv
import json
import threading
import time
from collections import Counter
from pathlib import Path

import pytest

from mavlink_bridge.logs.records import PhotoMarker
from mavlink_bridge.logs.tlog import TlogReader
from missions.cli import main

STEPS = 10
MISSION = f"""
[mission]
name = "dropout"
steps = {STEPS}
seed = 5

[team]
uavs = 4
sharing = "bm"
"""
SPEEDUP = 8.0
CUT_UAV = 2


def rows(path: Path) -> list[dict[str, str]]:
    if not path.exists():
        return []
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def cut_when_flying(out: Path, stub, after_rows: int, cut_s: float, done: threading.Event):
    """Cut ``stub``'s link for ``cut_s`` once ``flight.csv`` has ``after_rows`` rows."""

    def run():
        while not done.is_set():
            if len(rows(out / "flight.csv")) >= after_rows:
                stub.cut_link(cut_s)
                return
            time.sleep(0.02)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def fly_with_a_cut(tmp_path, with_stub, backend, *, cut_s, stub_config, settings=()):
    path = tmp_path / "mission.toml"
    path.write_text(MISSION, encoding="utf-8")
    stubs = [with_stub(instance=i, speedup=SPEEDUP, **stub_config) for i in range(4)]
    out = tmp_path / "run"
    done = threading.Event()
    cutter = cut_when_flying(out, stubs[CUT_UAV][0], 4 + 2 * 4, cut_s, done)  # in round 2
    args = ["fly", str(path), "--backend", backend, "--out", str(out), "--no-plots"]
    for _, url in stubs:
        args += ["--vehicle", url]
    for setting in settings:
        args += ["--set", setting]
    try:
        code = main(args)
    finally:
        done.set()
        cutter.join()
        modes = [stub.mode for stub, _ in stubs]
        for stub, _ in stubs:
            stub.stop()
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    return code, out, summary, modes


def check_turns(out: Path, flight: dict, uavs: int = 4) -> list[dict[str, str]]:
    """Every turn either photographed once or skipped once; photos match the tlogs."""
    flown = rows(out / "flight.csv")
    photos = [r for r in flown if r["event"] == "photo"]
    skipped = [r for r in flown if r["event"] == "skipped"]
    turns = Counter((r["step"], r["uav"]) for r in photos + skipped)
    assert set(turns.values()) == {1}, "a turn photographed or skipped twice"
    assert len(turns) == (STEPS + 1) * uavs, "a turn neither photographed nor skipped"
    assert flight["decisions"] == len(photos)
    for uav in range(uavs):
        records = TlogReader(out / f"flight_{uav}.tlog", system=uav + 1).records()
        markers = [r for r in records if isinstance(r, PhotoMarker)]
        mine = [r for r in photos if r["uav"] == str(uav)]
        assert [m.photo for m in markers] == list(range(len(mine)))  # none lost, none twice
        assert [m.step for m in markers] == [int(r["step"]) for r in mine]
    return flown


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_a_five_second_dropout_is_waited_out_and_the_uav_rejoins(tmp_path, with_stub, backend):
    """Shorter than the stub's own failsafe: the PX4 stub holds (its offboard setpoints
    stopped), is taken back into OFFBOARD when heard again, and flies the rest."""
    code, out, summary, _ = fly_with_a_cut(
        tmp_path, with_stub, backend, cut_s=5.0, stub_config={"gcs_timeout_s": 600.0}
    )
    flight = summary["flight"]
    assert code == 0, flight.get("abort_reason")
    assert flight["aborted"] is False and summary["interrupted"] is False
    (gap,) = flight["gaps"]
    assert gap["uav"] == CUT_UAV and gap["end_unix_s"] is not None
    assert 5.0 - 1.0 < gap["duration_s"] < 5.0 + 3.0, gap
    assert gap["mode_before"] == "OFFBOARD" and gap["mode_after"] == "HOLD", gap
    assert gap["armed_after"] is True and "taken back into OFFBOARD" in gap["outcome"], gap
    assert gap["turns_skipped"] >= 1 and gap["position_after_m"] is not None
    flown = check_turns(out, flight)
    skipped = [r for r in flown if r["event"] == "skipped"]
    assert len(skipped) == gap["turns_skipped"] and {r["uav"] for r in skipped} == {str(CUT_UAV)}
    events = [r["event"] for r in flown if r["uav"] == str(CUT_UAV) and r["event"] != "photo"]
    assert events[0] == "link_lost" and "link_back" in events
    after = [
        r for r in flown
        if r["uav"] == str(CUT_UAV) and r["event"] == "photo" and int(r["step"]) > gap["step_back"]
    ]  # fmt: skip
    assert after, "the UAV never flew again after its link came back"
    assert all("landed and disarmed" in line for line in flight["vehicles"]), flight


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_a_dropout_past_the_failsafe_leaves_the_returning_uav_alone(tmp_path, with_stub, backend):
    """Longer than the stub's data-link failsafe (hold, then return): the UAV comes back
    in RTL, is left to it (vehicle.resume_after_failsafe = false), the other three
    finish the mission."""
    code, out, summary, _ = fly_with_a_cut(
        tmp_path, with_stub, backend, cut_s=7.0,
        stub_config={"gcs_timeout_s": 8.0, "gcs_rtl_after_s": 16.0},
    )  # fmt: skip
    flight = summary["flight"]
    assert code == 0, flight.get("abort_reason")
    assert flight["aborted"] is False
    (gap,) = flight["gaps"]
    assert gap["uav"] == CUT_UAV and gap["mode_after"] in ("RTL", "LAND"), gap
    assert "left alone" in gap["outcome"] and "resume_after_failsafe" in gap["outcome"], gap
    flown = check_turns(out, flight)
    later = [r for r in flown if r["uav"] == str(CUT_UAV) and r["event"] == "skipped"]
    assert len(later) == gap["turns_skipped"] >= 1
    assert f"UAV {CUT_UAV}: left in {gap['mode_after']}" in " ".join(flight["vehicles"])


def test_resume_after_failsafe_takes_the_returning_uav_back(tmp_path, with_stub):
    code, out, summary, _ = fly_with_a_cut(
        tmp_path, with_stub, "pymavlink", cut_s=7.0,
        stub_config={"gcs_timeout_s": 8.0, "gcs_rtl_after_s": 16.0},
        settings=["vehicle.resume_after_failsafe=true"],
    )  # fmt: skip
    flight = summary["flight"]
    assert code == 0, flight.get("abort_reason")
    (gap,) = flight["gaps"]
    assert gap["mode_after"] in ("RTL", "LAND") and "taken back" in gap["outcome"], gap
    flown = check_turns(out, flight)
    assert any(
        r["uav"] == str(CUT_UAV) and r["event"] == "photo" and int(r["step"]) > gap["step_back"]
        for r in flown
    )


def test_abort_uav_drops_the_lost_uav_and_sends_it_home_when_heard(tmp_path, with_stub):
    code, out, summary, modes = fly_with_a_cut(
        tmp_path, with_stub, "pymavlink", cut_s=3.5, stub_config={"gcs_timeout_s": 600.0},
        settings=["vehicle.on_link_loss='abort_uav'"],
    )  # fmt: skip
    flight = summary["flight"]
    assert code == 0, flight.get("abort_reason")
    (gap,) = flight["gaps"]
    assert "abort_uav" in gap["outcome"] and "sent to rtl" in gap["outcome"], gap
    flown = check_turns(out, flight)
    assert not any(
        r["uav"] == str(CUT_UAV) and r["event"] == "photo" and int(r["step"]) > gap["step_lost"]
        for r in flown
    )
    assert modes[CUT_UAV] in ("RTL", "LAND"), modes


def test_abort_keeps_the_old_behaviour(tmp_path, with_stub):
    code, _, summary, _ = fly_with_a_cut(
        tmp_path, with_stub, "pymavlink", cut_s=5.0, stub_config={"gcs_timeout_s": 600.0},
        settings=["vehicle.on_link_loss='abort'"],
    )  # fmt: skip
    flight = summary["flight"]
    assert code == 2 and flight["aborted"] is True
    assert "nothing heard" in flight["abort_reason"], flight
    assert flight["gaps"] == []
