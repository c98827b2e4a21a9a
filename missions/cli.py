"""The ``uavsense`` command line: parse, call one command, print.

Errors in the user's input end in a one-line ``uavsense: error: ...`` and exit code 2;
Ctrl-C (or SIGTERM) ends a run with exit code 130 after its folder got what was done.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from missions import commands
from missions.config import MissionError
from missions.export.command import add_parser as _add_export
from missions.signals import StopSignals
from missions.view.command import add_parser as _add_view
from missions.view.command import add_view_arguments

__all__ = ["main"]

_DESCRIPTION = """\
UAV active sensing: one or several drones map a field (vegetation or not) by choosing,
step by step, where to fly and how high so that each photo removes the most
uncertainty from a belief map.

A mission file (TOML) says everything about a run: the field and its terrain, the
lattice of poses, the camera, the mapping, the planner, the team and, for flights,
the vehicles. Override any key with --set section.key=value."""

_EXAMPLES = """\
examples:
  uavsense sim missions/configs/quickstart.toml                 offline, in a second
  uavsense fly missions/configs/quickstart.toml                 on a bundled stub vehicle
  uavsense fly mission.toml --vehicle udpin://127.0.0.1:14540   on PX4 SITL or a drone
  uavsense experiment all --seeds 10                            the whole paper, REPORT.md
  uavsense experiment table2 --dask local                       on a Dask LocalCluster
  uavsense export runs/RUN --geotiff --plan                     for QGIS and QGroundControl
  uavsense sim mission.toml --view --pace 20                    watch it live in a browser
  uavsense view runs/RUN                                        a finished run, step by step
  uavsense view runs/RUN --export run.mp4                       the same as an animation
  uavsense doctor udpin://127.0.0.1:14540                       what a vehicle reports
  uavsense replay flight.tlog --terrain field.tif               a log's belief map
  uavsense replay runs/FLY-RUN --set mapping.lbp=evidence       a flight re-processed
  uavsense replay flight.ulg --live --speed 4                   a log as a live vehicle

Each run writes a folder (runs/NAME-seedN-TIME by default) with the resolved mission,
per-step metrics and trajectory, the final beliefs, plots and a summary; see
docs/run-folder.md. "uavsense COMMAND --help" lists a command's options."""


def _add_folder_arguments(p: argparse.ArgumentParser, default_out: str) -> None:
    """What every command that writes a run folder takes: where, overrides, plots."""
    p.add_argument("--out", metavar="DIR", help=f"run folder (default {default_out})")
    p.add_argument(
        "--set",
        action="append",
        metavar="SECTION.KEY=VALUE",
        help="override a mission key, e.g. --set sensor.fov_deg=46 (repeatable)",
    )
    p.add_argument("--overwrite", action="store_true", help="reuse a non-empty --out folder")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")


def _add_run_arguments(p: argparse.ArgumentParser) -> None:
    """What ``sim`` and ``fly`` share: the mission, its folder and overrides."""
    p.add_argument("config", help="mission file (TOML), e.g. missions/configs/quickstart.toml")
    _add_folder_arguments(p, "runs/NAME-seedN-TIME")
    p.add_argument("--seed", type=int, help="override mission.seed")


def _add_sim_and_fly(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    sim = sub.add_parser(
        "sim",
        help="run one mission in the offline simulator",
        description="Run one mission offline: every photo is taken at once from the "
        "lattice pose the planner chose.",
    )
    _add_run_arguments(sim)
    add_view_arguments(sim, live=True)
    sim.add_argument(
        "--pace",
        type=float,
        metavar="STEPS_PER_S",
        help="at most this many steps a second (to watch a run with --view)",
    )
    sim.set_defaults(func=commands.sim, stops_at_safe_points=True)

    fly = sub.add_parser(
        "fly",
        help="fly one mission on MAVLink vehicles (bundled stubs by default)",
        description="Fly one mission: each UAV's vehicle flies to the pose the planner "
        "chose and the photo is taken from where its telemetry says it arrived. Without "
        "--vehicle, fly starts one bundled stub vehicle per UAV.",
    )
    _add_run_arguments(fly)
    fly.add_argument(
        "--vehicle",
        action="append",
        metavar="stub|URL",
        help="one URL per UAV (repeat, in UAV order), e.g. udpin://127.0.0.1:14540 (PX4 "
        "SITL), tcp:127.0.0.1:5760 (ArduPilot SITL), serial:///dev/ttyUSB0:57600; "
        "or 'stub'",
    )
    fly.add_argument("--backend", choices=("mavsdk", "pymavlink"), help="vehicle.backend")
    fly.add_argument("--speedup", type=float, help="stubs' clock / wall clock (vehicle.speedup)")
    add_view_arguments(fly, live=True)
    fly.set_defaults(func=commands.fly, stops_at_safe_points=True)


def _add_experiment(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    exp = sub.add_parser(
        "experiment",
        help="reproduce the paper's tables and figures, or sweep a mission file",
        description="Run a built-in experiment (table1, fig4, table2, fig1, all), an "
        "experiment file of yours, or a mission file over --vary conditions; every run "
        "x seed on all cores (or on Dask). runs.csv, table.csv and table.md (mean ± sd "
        "over seeds) are kept up to date as runs finish; a named experiment ends with "
        "REPORT.md, the paper's values beside ours.",
    )
    exp.add_argument(
        "config", metavar="NAME|FILE", help="experiment name or file, or a mission file"
    )
    exp.add_argument(
        "--vary",
        action="append",
        metavar="SECTION.KEY=V1,V2,...",
        help="mission file only: a key to vary (repeatable: the cartesian product is run)",
    )
    exp.add_argument(
        "--seeds", type=int, help="seeds per condition (default: the experiment's, or 5)"
    )
    exp.add_argument("--seed", type=int, help="first seed (default mission.seed)")
    exp.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE")
    exp.add_argument(
        "--workers",
        "--jobs",
        dest="workers",
        type=int,
        help="runs at once: local processes (default: one per core), or --dask local workers",
    )
    where = exp.add_mutually_exclusive_group()
    where.add_argument(
        "--dask",
        choices=("local",),
        help="run on a Dask LocalCluster of --workers single-threaded processes",
    )
    where.add_argument(
        "--scheduler", metavar="tcp://HOST:PORT", help="run on this Dask scheduler's workers"
    )
    exp.add_argument(
        "--resume",
        action="store_true",
        help="continue in --out: skip the runs whose results are already there",
    )
    exp.add_argument("--out", metavar="DIR", help="experiment folder")
    exp.add_argument("--plots", action="store_true", help="also plot every run")
    exp.add_argument("--no-report", action="store_true", help="skip REPORT.md")
    exp.add_argument("--overwrite", action="store_true")
    exp.set_defaults(func=commands.experiment, stops_at_safe_points=True)


def _add_replay(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    rep = sub.add_parser(
        "replay",
        help="rebuild the belief map from a flight log, or re-publish it live",
        description="Replay a flight: a run folder of 'uavsense fly' (its photo markers "
        "give every photo's exact pose: the beliefs come out as in flight, unless --set "
        "changes the mapping) or any .tlog, PX4 .ulg or ArduPilot .bin (its photos found "
        "by --observe). Writes sim's run folder plus replay.json. With --live, sends the "
        "log as a live, read-only MAVLink vehicle instead.",
    )
    rep.add_argument("source", help="a .tlog, .ulg or .bin, or a run folder of uavsense fly")
    rep.add_argument("--mission", metavar="CONFIG", help="mission file for a log (field, camera)")
    rep.add_argument(
        "--terrain", metavar="synthetic|IMAGE", help="ground truth: 'synthetic' or an image file"
    )
    _add_folder_arguments(rep, "runs/replay-NAME-TIME")
    rep.add_argument("--sysid", type=int, help="the vehicle of a .tlog of several (system id)")
    rep.add_argument(
        "--observe",
        metavar="RULE",
        help="where photos were taken: markers, camera, hover[:SPEED_M_S[:DWELL_S]] or "
        "every:SECONDS (default: markers, else camera triggers, else hover)",
    )
    live = rep.add_argument_group("live re-publication")
    live.add_argument("--live", action="store_true", help="send the log as a live vehicle")
    live.add_argument("--speed", type=float, default=1.0, help="log seconds per second (1)")
    live.add_argument("--to", metavar="URL", help="where to (default udpout:127.0.0.1:14550)")
    live.add_argument("--start-s", type=float, default=0.0, help="skip this much of the log")
    live.add_argument("--duration-s", type=float, help="send only this much of the log")
    add_view_arguments(rep, live=True)
    rep.set_defaults(func=commands.replay, stops_at_safe_points=True)


def _add_stub(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    stub = sub.add_parser(
        "stub",
        help="run the bundled MAVLink stub vehicle(s)",
        description="Kinematic quadrotors that speak MAVLink 2 like PX4 SITL (or "
        "ArduCopter SITL): instance i is system i+1 and sends to UDP 14540+i. Point "
        "MAVSDK, pymavlink, MAVProxy or QGroundControl at them. Ctrl-C stops.",
    )
    stub.add_argument("--instances", type=int, default=1, help="vehicles (system ids 1..N)")
    stub.add_argument("--first-instance", type=int, default=0, help="index of the first instance")
    stub.add_argument("--flavour", default="px4", choices=("px4", "ardupilot"))
    stub.add_argument(
        "--firmware",
        default="current",
        choices=("current", "legacy"),
        help="legacy: behave like ArduCopter 3.5 (needs --flavour ardupilot)",
    )
    stub.add_argument("--speedup", type=float, default=1.0, help="vehicle time / wall time")
    stub.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help="pymavlink endpoint, e.g. udpout:127.0.0.1:14540 (one instance)",
    )
    stub.add_argument("--gcs", action="store_true", help="also send to UDP 14550 (QGC)")
    stub.add_argument("--gps-noise-m", type=float, default=0.0, help="GPS noise (1 sigma)")
    stub.add_argument("--wind-north-m-s", type=float, default=0.0)
    stub.add_argument("--wind-east-m-s", type=float, default=0.0)
    stub.add_argument("--home-lat-deg", type=float, help="home (default PX4 SITL's)")
    stub.add_argument("--home-lon-deg", type=float)
    stub.add_argument("--home-alt-amsl-m", type=float)
    stub.add_argument(
        "--battery-endurance-s", type=float, help="flight time on a full battery (1200)"
    )
    stub.add_argument(
        "--signing-key-file",
        metavar="PATH",
        help="MAVLink 2 signing: sign everything, drop what is unsigned or wrongly signed "
        "(the file holds 64 hex digits or a passphrase)",
    )
    radio = stub.add_argument_group("a bad radio")
    radio.add_argument("--loss", type=float, default=0.0, help="packet loss each way (0-1)")
    radio.add_argument("--latency-s", type=float, default=0.0, help="delay each way (s)")
    radio.add_argument(
        "--fault-seed", type=int, help="seed of the losses and GPS noise (default: instance)"
    )
    stub.set_defaults(func=commands.stub, stops_at_safe_points=True)


def _add_tools(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    doc = sub.add_parser(
        "doctor",
        help="report what a vehicle on a link says and what it lacks",
        description="Listen on a link and report every component heard, the autopilot, "
        "its mode, home, GPS, battery and position, and what a flight would still wait "
        "for and why.",
    )
    doc.add_argument("url", help="e.g. udpin://127.0.0.1:14540, tcp:127.0.0.1:5760")
    doc.add_argument("--listen-s", type=float, default=3.0, help="listen after the heartbeat")
    doc.add_argument("--timeout-s", type=float, default=10.0, help="wait for a heartbeat")
    doc.add_argument(
        "--wait-s",
        type=float,
        default=30.0,
        help="wait this long for a booting vehicle to be ready",
    )
    doc.set_defaults(func=commands.doctor)

    ter = sub.add_parser(
        "terrain",
        help="preview a terrain as PNG (or save it as .npy)",
        description="Build a mission's ground truth (synthetic, or from an aerial "
        "image) and save it as a picture or an array.",
    )
    ter.add_argument("--config", help="take the [field] of this mission file")
    ter.add_argument("--image", help="aerial RGB image or GeoTIFF (ExG pipeline)")
    ter.add_argument("--radius", type=float, help="synthetic terrain with this cluster radius")
    ter.add_argument("--cells", type=int, help="raster side in cells")
    ter.add_argument("--seed", type=int, help="seed of the synthetic terrain")
    ter.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE")
    ter.add_argument("--out", default="terrain.png", help="output .png or .npy")
    ter.set_defaults(func=commands.terrain)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="uavsense",
        description=_DESCRIPTION,
        epilog=_EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_sim_and_fly(sub)
    _add_experiment(sub)
    _add_export(sub)
    _add_view(sub)
    _add_replay(sub)
    _add_stub(sub)
    _add_tools(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``uavsense`` with ``argv`` (default: the process's arguments)."""
    args = _parser().parse_args(argv)
    stop = StopSignals(at_safe_points=getattr(args, "stops_at_safe_points", False))
    with stop.installed():
        try:
            code: int = args.func(args, stop)
            return code
        except MissionError as exc:
            print(f"uavsense: error: {exc}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print("\nuavsense: interrupted; the run folder keeps the steps done", file=sys.stderr)
            return 130


if __name__ == "__main__":
    sys.exit(main())
