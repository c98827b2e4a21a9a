"""The legacy firmware from the command line and the mission file: ``uavsense stub
--firmware``, ``vehicle.stub_firmware`` and the stubs ``fly`` starts."""

import shutil
import subprocess
import sys

import pytest

from mavlink_bridge.dialect import mav
from missions.cli import _parser
from missions.config import MissionError, parse_mission
from missions.sections import VehicleSection
from missions.stubs import start_stub


def test_stub_parses_firmware():
    args = _parser().parse_args(["stub", "--flavour", "ardupilot", "--firmware", "legacy"])
    assert (args.flavour, args.firmware) == ("ardupilot", "legacy")
    assert _parser().parse_args(["stub"]).firmware == "current"
    with pytest.raises(SystemExit):
        _parser().parse_args(["stub", "--firmware", "ancient"])


def test_stub_refuses_legacy_px4_in_one_line():
    exe = shutil.which("uavsense")
    cmd = [exe] if exe else [sys.executable, "-m", "missions.cli"]
    res = subprocess.run(
        [*cmd, "stub", "--firmware", "legacy"], capture_output=True, text=True, timeout=30
    )
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "firmware 'legacy' (ArduCopter 3.5) needs flavour 'ardupilot'" in res.stderr


def test_the_mission_key():
    assert VehicleSection().stub_firmware == "current"
    cfg = parse_mission({"vehicle": {"stub_flavour": "ardupilot", "stub_firmware": "legacy"}})
    assert cfg.vehicle.stub_firmware == "legacy"
    with pytest.raises(ValueError, match="stub_firmware"):
        parse_mission({"vehicle": {"stub_firmware": "ancient"}})


def test_fly_stubs_get_the_firmware(tmp_path, ground_station):
    vehicle = VehicleSection(stub_flavour="ardupilot", stub_firmware="legacy", speedup=5.0)
    stub = start_stub(0, (47.397742, 8.545594, 488.0), vehicle, tmp_path / "stub.log")
    gcs = ground_station(int(stub.url.rsplit(":", 1)[1]))
    try:
        assert gcs.pump(15, lambda: gcs.get("HEARTBEAT"))
        assert gcs.command(mav.MAV_CMD_REQUEST_MESSAGE, 148) == mav.MAV_RESULT_UNSUPPORTED
        assert gcs.command(mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1) == 0
        assert gcs.pump(3, lambda: gcs.get("AUTOPILOT_VERSION"))
        assert gcs.get("AUTOPILOT_VERSION").flight_sw_version == 0x030507FF
    finally:
        gcs.close()
        stub.stop()
    assert "--firmware" in stub.process.args


def test_fly_refuses_legacy_px4_stubs_before_starting_one(tmp_path):
    vehicle = VehicleSection(stub_firmware="legacy")
    with pytest.raises(MissionError, match=r"needs vehicle\.stub_flavour = 'ardupilot'"):
        start_stub(0, (47.397742, 8.545594, 488.0), vehicle, tmp_path / "stub.log")
    assert not (tmp_path / "stub.log").exists()
