"""Flight benchmarks: ``uavsense fly`` on stub vehicles, wall time and bridge overhead.

    python bench/bench_fly.py                 # quickstart (1 UAV, 100 steps) and 4 UAVs
    python bench/bench_fly.py --backend pymavlink --steps 50
    python bench/bench_fly.py --sitl PATH/arducopter --speedup 1 --steps 5
    python bench/bench_fly.py --px4 PATH/px4/bin/px4 --steps 10
    python bench/bench_fly.py --sitl PATH/arducopter --px4 PATH/px4/bin/px4   # both

Prints, per case and backend: total wall time of the command (start-up, stubs, take-off,
flight, landing, outputs), flight time, and the per-decision bridge overhead — the time
from the telemetry sample that showed arrival to the next target sent (photo, map
update, sharing and planning included). Targets (issue 5): quickstart ≤ 60 s, 4 UAVs ×
100 rounds ≤ 120 s, overhead ≤ 20 ms.

With ``--sitl PATH`` (an ArduCopter SITL binary; its defaults ``--sitl-defaults``, by
default ``copter.parm`` beside it) and/or ``--px4 PATH`` (a PX4 SITL executable, SIH
quadrotor) the quickstart flies instead on a fresh vehicle per autopilot and backend
(started by the integration suite's process managers; ArduCopter at ``--speedup``, PX4
at ``--px4-speedup``): per backend the wall time, the mean and max flight time per
decision, the mean arrival error, and the ratios mavsdk / pymavlink.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SITL_HOME = (47.397742, 8.545594, 488.0)  # the quickstart's field anchor (its default)
CASES = {
    "quickstart (1 UAV)": ("missions/configs/quickstart.toml", []),
    "4 UAVs, BM": (
        "missions/configs/table2-real-team.toml",
        ["--set", "team.sharing='bm'", "--set", "vehicle.speedup=40"],
    ),
}


def run(config: str, extra: list[str], backend: str, steps: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        cmd = [
            sys.executable, "-m", "missions.cli", "fly", str(ROOT / config), "--out", str(out),
            "--no-plots", "--backend", backend, "--set", f"mission.steps={steps}", *extra,
        ]  # fmt: skip
        t0 = time.perf_counter()
        res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        if res.returncode != 0:
            sys.exit(f"{' '.join(cmd)}: exit {res.returncode}\n{res.stdout}{res.stderr}")
        wall_s = time.perf_counter() - t0
        summary = json.loads((out / "summary.json").read_text())
    return {"wall_s": wall_s, **summary["flight"]}


def _on_sitl(autopilot: str, args: argparse.Namespace, folder: Path) -> Any:
    """A fresh simulated vehicle of ``autopilot`` (a context manager of its processes),
    started by the integration suite's process managers."""
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    from tests.integration import arducopter_sitl, px4_sitl
    from tests.integration.sitl_common import Home

    homes = [Home(*SITL_HOME)]
    if autopilot == "px4":
        binary = Path(args.px4).expanduser().resolve()
        return px4_sitl.running(binary, folder, homes, speed_factor=args.px4_speedup)
    binary = Path(args.sitl).expanduser().resolve()
    defaults = Path(args.sitl_defaults) if args.sitl_defaults else binary.parent / "copter.parm"
    return arducopter_sitl.running(binary, defaults, folder, homes, speedup=args.speedup)


def run_sitl(autopilot: str, args: argparse.Namespace, backend: str) -> dict:
    """The quickstart on a fresh vehicle of ``autopilot`` (stopped afterwards)."""
    with tempfile.TemporaryDirectory() as tmp, _on_sitl(autopilot, args, Path(tmp)) as procs:
        extra = ["--set", f"vehicle.connect={procs[0].url}"]
        return run("missions/configs/quickstart.toml", extra, backend, args.steps)


def main_sitl(args: argparse.Namespace) -> None:
    backends = args.backend or ["pymavlink", "mavsdk"]
    clocks = {"arducopter": f"ArduCopter SITL, speed-up {args.speedup:g}",
              "px4": f"PX4 SITL (SIH), speed factor {args.px4_speedup:g}"}  # fmt: skip
    for autopilot in [a for a, given in (("arducopter", args.sitl), ("px4", args.px4)) if given]:
        print(f"quickstart (1 UAV, {args.steps} steps) on {clocks[autopilot]}")
        print(f"{'backend':<10} {'wall s':>7} {'flight_s mean':>13} {'max':>6} {'arrival m':>9}")
        results = {}
        for backend in backends:
            r = results[backend] = run_sitl(autopilot, args, backend)
            f, e = r["flight_s"], r["arrival_error_m"]
            print(f"{backend:<10} {r['wall_s']:>7.1f} {f['mean']:>13.2f} {f['max']:>6.2f} "
                  f"{e['mean']:>9.3f}", flush=True)  # fmt: skip
        if {"mavsdk", "pymavlink"} <= results.keys():
            m, p = results["mavsdk"], results["pymavlink"]
            print(
                f"mavsdk / pymavlink: wall {m['wall_s'] / p['wall_s']:.2f}, flight_s mean "
                f"{m['flight_s']['mean'] / p['flight_s']['mean']:.2f}, max "
                f"{m['flight_s']['max'] / p['flight_s']['max']:.2f}"
            )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--backend", action="append", choices=("mavsdk", "pymavlink"))
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--sitl", metavar="PATH", help="fly on ArduCopter SITL (this binary)")
    p.add_argument("--sitl-defaults", metavar="PARM", help="its defaults (copter.parm beside)")
    p.add_argument("--speedup", type=float, default=1.0, help="the ArduCopter SITL's speed-up")
    p.add_argument("--px4", metavar="PATH", help="fly on PX4 SITL (its bin/px4; SIH quadrotor)")
    p.add_argument("--px4-speedup", type=float, default=1.0, help="PX4_SIM_SPEED_FACTOR")
    args = p.parse_args()
    if args.sitl or args.px4:
        main_sitl(args)
        return
    print(f"{'case':<20} {'backend':<10} {'wall s':>7} {'flight s':>8} "
          f"{'overhead ms: mean':>18} {'p50':>6} {'p95':>6} {'max':>7}")  # fmt: skip
    for name, (config, extra) in CASES.items():
        for backend in args.backend or ["mavsdk", "pymavlink"]:
            r = run(config, extra, backend, args.steps)
            o = r["bridge_overhead_ms"]
            print(
                f"{name:<20} {backend:<10} {r['wall_s']:>7.1f} {r['flight_wall_s']:>8.1f} "
                f"{o['mean']:>18.2f} {o['p50']:>6.2f} {o['p95']:>6.2f} {o['max']:>7.1f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
