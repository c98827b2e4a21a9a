"""What each ``uavsense`` command does: call one library function, print its result.

Every function takes the parsed command line and the process's
:class:`~missions.signals.StopSignals` (Ctrl-C, SIGTERM), and returns the exit code;
errors in the user's input are :class:`~missions.config.MissionError` (the command
line prints them as one line).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import urlsplit

from missions import atomic
from missions.config import MissionConfig, MissionError, Override, load_mission, parse_override
from missions.progress import StepProgress
from missions.signals import StopSignals

if TYPE_CHECKING:
    from lattice_sim.stub_vehicle.vehicle import StubVehicle

__all__ = ["doctor", "experiment", "fly", "replay", "sim", "stub", "terrain", "warn_recording"]


def _default_out(name: str, seed: int) -> Path:
    return Path("runs") / f"{name}-seed{seed}-{time.strftime('%Y%m%d-%H%M%S')}"


def _overrides(args: argparse.Namespace) -> list[Override]:
    """``--set`` then ``--seed``, as values."""
    out = [parse_override(s) for s in (args.set or [])]
    if getattr(args, "seed", None) is not None:
        out.append(("mission.seed", args.seed))
    return out


def _mission_and_out(
    args: argparse.Namespace, extra: Sequence[Override] = ()
) -> tuple[MissionConfig, Path]:
    cfg = load_mission(args.config, [*_overrides(args), *extra])
    out = Path(args.out) if args.out else _default_out(cfg.mission.name, cfg.mission.seed)
    return cfg, out


@contextmanager
def _progress(cfg: MissionConfig) -> Iterator[StepProgress]:
    bar = StepProgress(cfg.mission.name)
    try:
        yield bar
    finally:
        bar.close()


def sim(args: argparse.Namespace, stop: StopSignals) -> int:
    from missions.sim import run_sim
    from missions.view.command import live_view, view_options

    cfg, out = _mission_and_out(args)
    if args.pace is not None and args.pace <= 0:
        raise MissionError(f"--pace {args.pace:g}: give steps per second > 0")
    with live_view(view_options(args), stop) as started:
        with _progress(cfg) as bar:
            summary = run_sim(
                cfg,
                out,
                overwrite=args.overwrite,
                plots=not args.no_plots,
                progress=bar,
                stop=stop,
                started=started,
                pace_steps_per_s=args.pace,
            )
        f = summary["final"]
        print(
            f"{cfg.mission.name}: {summary['steps']} steps, entropy {f['entropy']:.1f} nats, "
            f"MSE {f['mse']:.4f}, coverage {f['coverage']:.3f}, "
            f"mean altitude {summary['mean_altitude_m']:.2f} m, "
            f"{summary['ms_per_step']:.2f} ms/step"
        )
        print(f"run folder: {out}", flush=True)
        warn_recording(summary)
    return 0


def warn_recording(summary: dict[str, Any]) -> None:
    """A run whose belief_steps.bin could not be written whole says so (the run's
    other outputs are complete)."""
    error = summary.get("belief_steps_error")
    if error:
        print(f"uavsense: warning: {error}", file=sys.stderr)


def fly(args: argparse.Namespace, stop: StopSignals) -> int:
    from missions.fly import run_fly
    from missions.view.command import linger, view_options

    extra: list[Override] = []
    if args.backend:
        extra.append(("vehicle.backend", args.backend))
    if args.speedup is not None:
        extra.append(("vehicle.speedup", args.speedup))
    if args.vehicle:
        extra.append(("vehicle.connect", ",".join(args.vehicle)))
    cfg, out = _mission_and_out(args, extra)
    view = view_options(args)
    v = cfg.vehicle
    urls = v.urls()
    where = (
        ", ".join(urls)
        if urls
        else f"{cfg.team.uavs} stub vehicle(s) ({v.stub_flavour}, speed-up {v.speedup:g}x)"
    )
    print(f"flying {cfg.mission.name} on {where} with {v.backend}", flush=True)
    with _progress(cfg) as bar:
        summary = run_fly(
            cfg,
            out,
            overwrite=args.overwrite,
            plots=not args.no_plots,
            progress=bar,
            stop=stop,
            say=bar.write,
            view=view,
        )
    f, fl = summary["final"], summary["flight"]
    over = fl["bridge_overhead_ms"] or {}
    print(
        f"{cfg.mission.name}: {summary['steps']} steps flown in {fl['flight_wall_s']:.1f} s, "
        f"entropy {f['entropy']:.1f} nats, MSE {f['mse']:.4f}, coverage {f['coverage']:.3f}; "
        f"bridge overhead {over.get('mean', float('nan')):.2f} ms mean, "
        f"{over.get('p95', float('nan')):.2f} ms p95 per decision"
    )
    print("vehicles: " + "; ".join(fl["vehicles"]))
    print(f"run folder: {out}", flush=True)
    warn_recording(summary)
    if view is not None and not stop.requested:
        # The flight's loop has ended: a process of its own serves on, at the same address.
        port = urlsplit(fl.get("view_url", "")).port
        linger(out, view if port is None else dataclasses.replace(view, port=port), stop)
    return 0


def replay(args: argparse.Namespace, stop: StopSignals) -> int:
    from missions.replay.command import replay as run

    return run(args, stop)


def terrain(args: argparse.Namespace, stop: StopSignals) -> int:
    import numpy as np

    from missions import report
    from missions.build import Streams, build_terrain
    from missions.config import apply_overrides, parse_mission

    overrides = _overrides(args)
    if args.image:
        overrides += [("field.terrain", "image"), ("field.image", str(Path(args.image).resolve()))]
    if args.radius is not None:
        overrides += [("field.terrain", "synthetic"), ("field.cluster_radius", args.radius)]
    if args.cells is not None:
        overrides.append(("field.cells", args.cells))
    if args.config:
        cfg = load_mission(args.config, overrides)
    else:
        cfg = parse_mission(apply_overrides({}, overrides), base=Path.cwd())
    ground = build_terrain(cfg, Streams.from_seed(cfg.mission.seed, 1).terrain)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == ".npy":
        with atomic.replacing(out) as tmp:
            np.save(tmp, ground)
    else:
        title = f"terrain ({cfg.field.terrain})"
        report.plot_map(out, ground, title=title, size_m=cfg.field.size_m, cmap="Greens")
    print(
        f"{out}: {ground.shape[0]}x{ground.shape[1]} cells, vegetation fraction {ground.mean():.3f}"
    )
    return 0


def experiment(args: argparse.Namespace, stop: StopSignals) -> int:
    from missions.experiments.command import experiment as run

    return run(args, stop)


def stub(args: argparse.Namespace, stop: StopSignals) -> int:
    from lattice_sim.stub_vehicle.config import StubConfig
    from lattice_sim.stub_vehicle.kinematics import Limits
    from lattice_sim.stub_vehicle.link import Faults
    from lattice_sim.stub_vehicle.vehicle import StubVehicle
    from mavlink_bridge import signing

    if args.instances < 1:
        raise MissionError(f"--instances {args.instances}: must be at least 1")
    if args.connect and args.instances > 1:
        raise MissionError(
            f"--connect with --instances {args.instances}: give endpoints for one instance, "
            "or let instance i use udpout:127.0.0.1:14540+i"
        )
    home: dict[str, Any] = {
        k: getattr(args, k)
        for k in ("home_lat_deg", "home_lon_deg", "home_alt_amsl_m")
        if getattr(args, k) is not None
    }
    limits: dict[str, Any] = (
        {"limits": Limits(battery_endurance_s=args.battery_endurance_s)}
        if args.battery_endurance_s is not None
        else {}
    )
    key = None
    if args.signing_key_file:
        try:
            key = signing.load_key(args.signing_key_file)
        except signing.SigningError as exc:
            raise MissionError(f"uavsense stub --signing-key-file: {exc}") from None
    vehicles = []
    for i in range(args.first_instance, args.first_instance + args.instances):
        endpoints = tuple(args.connect or ()) or (f"udpout:127.0.0.1:{14540 + i}",)
        if args.gcs:
            endpoints = (*endpoints, "udpout:127.0.0.1:14550")
        try:
            seed = i if args.fault_seed is None else args.fault_seed + i
            faults = Faults(args.loss, args.loss, args.latency_s, seed)
            config = StubConfig(
                instance=i,
                faults=faults,
                signing_key=key,
                flavour=args.flavour,
                firmware=args.firmware,
                speedup=args.speedup,
                connect=endpoints,
                gps_noise_m=args.gps_noise_m,
                wind_ned_m_s=(args.wind_north_m_s, args.wind_east_m_s, 0.0),
                **home,
                **limits,
            )
        except ValueError as exc:
            raise MissionError(f"uavsense stub: {exc}") from None
        vehicles.append(StubVehicle(config))
    label = args.flavour + (" 3.5 legacy firmware" if args.firmware == "legacy" else "")
    if key is not None:
        label += f", MAVLink 2 signing with key {signing.fingerprint(key)}"
    return _serve(vehicles, label, args.speedup, stop)


def _serve(vehicles: list[StubVehicle], flavour: str, speedup: float, stop: StopSignals) -> int:
    try:
        for v in vehicles:
            v.start()
            print(
                f"stub vehicle: system {v.config.system_id} ({flavour}, speed-up "
                f"{speedup:g}x) sending to {', '.join(v.config.endpoints)}",
                flush=True,
            )
        print("Ctrl-C stops", flush=True)
        stop.wait()
    except KeyboardInterrupt:  # a second Ctrl-C while the vehicles start
        pass
    finally:
        for v in vehicles:
            v.stop()
            f = v.config.faults
            if f.loss_in or f.loss_out or f.latency_s:
                print(f"stub vehicle: system {v.config.system_id}: bad radio: {v.link.summary()}")
    print("uavsense: stub vehicles stopped", file=sys.stderr)
    return 130


def doctor(args: argparse.Namespace, stop: StopSignals) -> int:
    from mavlink_bridge.doctor import diagnose
    from mavlink_bridge.errors import BridgeError

    try:
        report = diagnose(
            args.url,
            listen_s=args.listen_s,
            timeout_s=args.timeout_s,
            wait_s=args.wait_s,
            progress=lambda missing: print(
                "waiting: " + "; ".join(missing), file=sys.stderr, flush=True
            ),
        )
    except (BridgeError, ValueError) as exc:
        raise MissionError(str(exc)) from None
    print("\n".join(report.lines()))
    return 0 if not report.missing else 1
