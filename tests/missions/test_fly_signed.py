"""``fly`` with MAVLink 2 signing: the stubs and the bridge share a key, every packet on
the wire is signed, and the key appears nowhere in the run folder."""

import json

import pytest

from mavlink_bridge import signing
from mavlink_bridge.dialect import mav
from missions.cli import main

PASSPHRASE = "correct horse battery staple"
MISSION = """
[mission]
name = "signed"
steps = 3
seed = 2

[team]
uavs = 2

[vehicle]
speedup = 20
signing_key_file = "{key}"
"""


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_fly_with_a_signing_key_flies_and_never_writes_the_key(tmp_path, backend):
    key_file = tmp_path / "vehicle.key"
    key_file.write_text(PASSPHRASE + "\n", encoding="utf-8")
    key = signing.load_key(key_file)
    path = tmp_path / "mission.toml"
    path.write_text(MISSION.format(key=key_file), encoding="utf-8")
    out = tmp_path / "run"
    code = main(["fly", str(path), "--backend", backend, "--out", str(out), "--no-plots"])
    flight = json.loads((out / "summary.json").read_text(encoding="utf-8"))["flight"]
    assert code == 0, flight.get("abort_reason")
    assert flight["decisions"] == 2 * 4
    for uav in range(2):
        parser = mav.MAVLink(None)
        parser.robust_parsing = True  # the records' timestamps are skipped as noise
        messages = parser.parse_buffer((out / f"flight_{uav}.tlog").read_bytes()) or []
        sent = [  # what went on the wire: not our photo markers, written to the tlog only
            m for m in messages
            if not m.get_type().startswith(("BAD_DATA", "UNKNOWN"))  # timestamp bytes
            and (m.get_type() != "STATUSTEXT" or m.get_srcSystem() == uav + 1)
        ]  # fmt: skip
        ours = [m for m in sent if m.get_srcSystem() != uav + 1]  # MAVSDK's too
        theirs = [m for m in sent if m.get_srcSystem() == uav + 1]
        assert len(ours) > 20 and len(theirs) > 100
        unsigned = [m.get_type() for m in sent if not m.get_msgbuf()[2] & mav.MAVLINK_IFLAG_SIGNED]
        assert unsigned == []
        log = (out / f"stub_{uav}.log").read_text(encoding="utf-8")
        assert f"signing with key {signing.fingerprint(key)}" in log
        assert "Rejected" not in log
    for f in out.iterdir():  # the key, in any spelling, is in no file
        data = f.read_bytes()
        for secret in (key, key.hex().encode(), PASSPHRASE.encode()):
            assert secret not in data, f.name


def test_an_unreadable_key_file_is_refused_before_anything_is_written(tmp_path, capsys):
    path = tmp_path / "mission.toml"
    path.write_text(MISSION.format(key=tmp_path / "missing.key"), encoding="utf-8")
    out = tmp_path / "run"
    assert main(["fly", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "vehicle.signing_key_file" in err and "missing.key" in err and "cannot read" in err
    assert not out.exists()
