"""``uavsense replay``: what the command line runs and prints."""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mavlink_bridge.errors import BridgeError
from missions.commands import warn_recording
from missions.config import MissionError, Override, parse_override
from missions.progress import StepProgress
from missions.signals import StopSignals
from missions.view.command import live_view, view_options

__all__ = ["replay"]


def _overrides(args: argparse.Namespace) -> list[Override]:
    out = [parse_override(s) for s in (args.set or [])]
    if args.terrain == "synthetic":
        out.append(("field.terrain", "synthetic"))
    elif args.terrain:
        path = Path(args.terrain).expanduser()
        if not path.is_file():
            raise MissionError(f"--terrain {args.terrain!r}: no such image file "
                               "(give an aerial image or GeoTIFF, or 'synthetic')")  # fmt: skip
        out += [("field.terrain", "image"), ("field.image", str(path.resolve()))]
    return out


def _describe(info: dict[str, Any]) -> list[str]:
    lines = []
    for log in info["logs"]:
        gaps = len(log["gaps"])
        lines.append(
            f"{Path(log['path']).name}: {log['format']}, {log['duration_s']:.1f} s, "
            f"{log['samples']} samples, {gaps} gap{'s' if gaps != 1 else ''}, "
            f"{log['photos']['count']} photos"
        )
        lines += [f"  warning: {w}" for w in log["warnings"]]
    a = info["anchor"]
    lines.append(
        f"{info['photos']} photos by {info['rule']}; field frame from the {a['from']} "
        f"({a['lat_deg']:.7f}, {a['lon_deg']:.7f}, {a['alt_amsl_m']:.2f} m AMSL)"
    )
    if info.get("photos_below_1m_left_out"):
        lines.append(f"  {info['photos_below_1m_left_out']} photos from the ground left out")
    return lines


def _live(args: argparse.Namespace, stop: StopSignals) -> int:
    from mavlink_bridge.playback import DEFAULT_TO, Playback

    to = args.to or DEFAULT_TO
    duration_s = math.inf if args.duration_s is None else args.duration_s
    window = {"start_s": args.start_s, "duration_s": duration_s}
    try:
        playback = Playback(args.source, to, speed=args.speed, system=args.sysid, **window)
    except (BridgeError, ValueError) as exc:
        raise MissionError(str(exc)) from None
    print(f"re-publishing {args.source} ({playback.reader.format}) to {to} at {args.speed:g}x; "
          "read-only (commands are refused); Ctrl-C stops", flush=True)  # fmt: skip
    try:
        stats = playback.run(stop=lambda: stop.requested)
    except BridgeError as exc:
        raise MissionError(str(exc)) from None
    print(f"sent {stats.packets} packets: {stats.log_s:.1f} s of log in {stats.wall_s:.1f} s, "
          f"{stats.refused} commands refused")  # fmt: skip
    return 130 if stats.stopped else 0


def replay(args: argparse.Namespace, stop: StopSignals) -> int:
    if args.live:
        if args.view:
            raise MissionError(
                "--live --view: --live sends the log as a vehicle (watch it in a ground "
                "station); drop --live to watch the replayed maps with --view"
            )
        return _live(args, stop)
    with live_view(view_options(args), stop) as started:
        return _replay(args, stop, started)


def _replay(
    args: argparse.Namespace, stop: StopSignals, started: Callable[[Path], None] | None
) -> int:
    from missions.replay.photos import parse_observe
    from missions.replay.plan import plan_replay
    from missions.replay.run import run_replay

    observe = parse_observe(args.observe) if args.observe else None
    try:
        plan = plan_replay(args.source, mission=args.mission, overrides=_overrides(args),
                           observe=observe, system=args.sysid,
                           stop=lambda: stop.requested)  # fmt: skip
    except BridgeError as exc:
        raise MissionError(str(exc)) from None
    except KeyboardInterrupt:
        print("\nuavsense: interrupted while reading the logs; nothing written", file=sys.stderr)
        return 130
    cfg = plan.config
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = Path(args.out) if args.out else Path("runs") / f"replay-{cfg.mission.name}-{stamp}"
    print("\n".join(_describe(plan.info)), flush=True)
    bar = StepProgress(cfg.mission.name)
    try:
        summary = run_replay(plan, out, overwrite=args.overwrite, plots=not args.no_plots,
                             progress=bar, stop=stop, started=started)  # fmt: skip
    finally:
        bar.close()
    f, r = summary["final"], summary["replay"]
    d = r["decisions"]
    if f:
        print(
            f"{cfg.mission.name}: {summary['steps']} steps replayed, entropy "
            f"{f['entropy']:.1f} nats, MSE {f['mse']:.4f}, coverage {f['coverage']:.3f}; the "
            f"planner chose the flown pose {d['as_flown']} of {d['total']} times"
        )
    else:
        print(f"{cfg.mission.name}: no step replayed")
    if "missing" in r:
        m = r["missing"]
        print(f"stopped at step {m['step']}: the logs have no photo of UAV {m['uav']} there")
    print(f"run folder: {out}", flush=True)
    warn_recording(summary)
    return 0 if r["complete"] else 1
