"""The export subcommand: registered on a parser as missions.cli does, run, printed."""

import argparse
import json

import pytest

from missions.config import MissionError
from missions.export.command import add_parser
from missions.signals import StopSignals


def _parser():
    p = argparse.ArgumentParser(prog="uavsense")
    add_parser(p.add_subparsers(dest="command", required=True, metavar="COMMAND"))
    return p


def _run(*argv):
    args = _parser().parse_args(["export", *map(str, argv)])
    return args.func(args, StopSignals())


def test_the_options_and_their_defaults():
    args = _parser().parse_args(["export", "runs/x"])
    assert (args.run, args.out, args.autopilot, args.hold_s, args.north_up) == (
        "runs/x", None, "px4", 0.0, False)  # fmt: skip
    assert not any(getattr(args, f) for f in ("geotiff", "geojson", "plan", "waypoints"))
    with pytest.raises(SystemExit):
        _parser().parse_args(["export", "runs/x", "--autopilot", "inav"])


def test_help_lists_the_formats(capsys):
    with pytest.raises(SystemExit) as exc:
        _parser().parse_args(["export", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for option in ("--geotiff", "--geojson", "--plan", "--waypoints", "--out", "--autopilot"):
        assert option in out
    assert "uavsense[geo]" in out


def test_export_prints_every_file(sim_run, tmp_path, capsys):
    code = _run(sim_run(), "--plan", "--waypoints", "--out", tmp_path, "--autopilot",
                "ardupilot", "--hold-s", "1.5", "--home-alt-amsl-m", "487")  # fmt: skip
    assert code == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines == [str(tmp_path / "uav0.plan"), str(tmp_path / "uav0.waypoints"),
                     f"exported 2 files to {tmp_path}"]  # fmt: skip
    m = json.loads((tmp_path / "uav0.plan").read_text())["mission"]
    assert m["firmwareType"] == 3 and m["plannedHomePosition"][2] == 487.0
    assert m["items"][1]["params"][0] == 1.5
    assert m["items"][1]["params"][6] == pytest.approx(1.0 + 5.412658773652742)


def test_notes_are_printed(sim_run, copy_of, tmp_path, capsys):
    folder = copy_of(sim_run())
    (folder / "belief_final.npz").unlink()
    assert _run(folder, "--out", tmp_path) == 0
    out = capsys.readouterr().out
    assert out.startswith("note: GeoTIFFs left out: ") and "exported 3 files" in out


def test_errors_are_mission_errors_for_the_one_line_report(tmp_path):
    with pytest.raises(MissionError, match="no such run folder"):
        _run(tmp_path / "nothing")
