"""``uavsense export``: its command line, and what it prints.

``missions.cli`` registers the subcommand with :func:`add_parser`; the work is
:func:`missions.export.writer.export_run`.
"""

from __future__ import annotations

import argparse

from missions.export.qgc_plan import FIRMWARE_TYPES
from missions.signals import StopSignals

__all__ = ["add_parser", "export"]

_DESCRIPTION = """\
Export a run folder of sim, fly or replay for GIS and ground stations: the final
beliefs and the ground truth as GeoTIFFs in the field's UTM zone (belief.tif,
truth.tif; needs rasterio: pip install 'uavsense[geo]'), every UAV's flown and
planned path and its photos as GeoJSON (paths.geojson), and each UAV's photo
positions as a mission for QGroundControl (uavN.plan) and Mission Planner
(uavN.waypoints). Without a format option, all of them. See docs/exports.md."""


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``export`` with the ``uavsense`` subcommands."""
    p = sub.add_parser(
        "export",
        help="export a run folder as GeoTIFF, GeoJSON and missions (.plan, .waypoints)",
        description=_DESCRIPTION,
    )
    p.add_argument("run", metavar="RUN", help="a run folder of uavsense sim, fly or replay")
    which = p.add_argument_group("formats (default: all)")
    which.add_argument("--geotiff", action="store_true", help="belief.tif and truth.tif")
    which.add_argument("--geojson", action="store_true", help="paths.geojson")
    which.add_argument("--plan", action="store_true", help="uavN.plan (QGroundControl)")
    which.add_argument("--waypoints", action="store_true", help="uavN.waypoints (Mission Planner)")
    p.add_argument("--out", metavar="DIR", help="where the files go (default RUN/export)")
    mission = p.add_argument_group("missions (.plan, .waypoints)")
    mission.add_argument(
        "--autopilot",
        choices=tuple(FIRMWARE_TYPES),
        default="px4",
        help="the .plan's firmware type (QGroundControl sends a plan only to its family)",
    )
    mission.add_argument(
        "--hold-s", type=float, default=0.0, metavar="S", help="hover time at each waypoint (0)"
    )
    mission.add_argument(
        "--home-alt-amsl-m",
        type=float,
        metavar="M",
        help="home's altitude above mean sea level, which relative altitudes are above "
        "(default field.origin_alt_amsl_m: home on the field's ground)",
    )
    p.add_argument(
        "--north-up",
        action="store_true",
        help="north-up GeoTIFFs (no rotation term; the far corners off by the UTM convergence)",
    )
    p.set_defaults(func=export)


def export(args: argparse.Namespace, stop: StopSignals) -> int:
    """Run ``uavsense export`` with the parsed arguments; prints the files written."""
    from missions.export.writer import FORMATS, export_run

    formats = [f for f in FORMATS if getattr(args, f)]
    result = export_run(
        args.run,
        args.out,
        formats,
        autopilot=args.autopilot,
        hold_s=args.hold_s,
        home_alt_amsl_m=args.home_alt_amsl_m,
        north_up=args.north_up,
    )
    for note in result.notes:
        print(f"note: {note}")
    for path in result.files:
        print(path)
    print(f"exported {len(result.files)} files to {result.out_dir}")
    return 0
