"""Soak: ``uavsense fly`` with 8 UAVs on stubs for half an hour of vehicle time, the
memory of every process watched.

    python bench/bench_soak.py                       # 8 UAVs, 1800 s of vehicle time
    python bench/bench_soak.py --uavs 4 --vehicle-s 600 --speedup 20

Flies a BM team mission (rounds until the stubs' clocks passed ``--vehicle-s``: the
stubs run at ``--speedup``), sampling each second the resident memory (VmRSS) of the
``fly`` process and of its stub processes. Prints the mission's figures, then for
``fly`` and for the stubs (summed) the memory after the first tenth of the flight, at
the end, and the growth per hour of vehicle time (a leak shows as a growth that does
not level off: compare two lengths), and per vehicle the message rates both ways, from
its ``.tlog``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MISSION = "missions/configs/table2-real-team.toml"


def rss_kib(pid: int) -> int:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def children(pid: int) -> list[int]:
    try:
        return [int(p) for p in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def message_counts(tlog: Path, system: int) -> tuple[int, int]:
    """Packets in ``tlog`` from vehicle ``system``, and from everyone else (to it)."""
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(tlog), dialect="ardupilotmega")
    down = up = 0
    while (msg := log.recv_msg()) is not None:
        if msg.get_type() == "BAD_DATA":
            continue
        if msg.get_srcSystem() == system:
            down += 1
        else:
            up += 1
    log.close()
    return down, up


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--uavs", type=int, default=8)
    ap.add_argument("--vehicle-s", type=float, default=1800.0, help="vehicle seconds to fly")
    ap.add_argument("--speedup", type=float, default=40.0)
    ap.add_argument("--backend", default="pymavlink", choices=("pymavlink", "mavsdk"))
    ap.add_argument("--seconds-per-round", type=float, default=1.0,
                    help="wall s a round of 8 UAVs takes (sizes the mission)")  # fmt: skip
    args = ap.parse_args()
    wall_s = args.vehicle_s / args.speedup
    steps = max(5, int(wall_s / (args.seconds_per_round / 8 * args.uavs)))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        cmd = [
            sys.executable, "-m", "missions.cli", "fly", str(ROOT / MISSION), "--out", str(out),
            "--no-plots", "--backend", args.backend, "--set", f"team.uavs={args.uavs}",
            "--set", "team.sharing='bm'", "--set", f"mission.steps={steps}",
            "--set", f"vehicle.speedup={args.speedup}",
            # A stub's battery lasts an hour and returns at 15 %: a soak needs more.
            "--set", f"vehicle.stub_battery_endurance_s={max(3600.0, 3 * args.vehicle_s)}",
        ]  # fmt: skip
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        samples: list[tuple[float, int, int]] = []
        t0 = time.monotonic()
        while proc.poll() is None:
            stubs = sum(rss_kib(c) for c in children(proc.pid))
            samples.append((time.monotonic() - t0, rss_kib(proc.pid), stubs))
            time.sleep(1.0)
        if proc.returncode != 0:
            sys.exit(f"fly failed ({proc.returncode}): {proc.stderr.read().decode()[-2000:]}")
        summary = json.loads((out / "summary.json").read_text())
        rates = [message_counts(out / f"flight_{i}.tlog", i + 1) for i in range(args.uavs)]
    f = summary["flight"]
    vehicle_s = f["flight_wall_s"] * args.speedup
    print(
        f"{args.uavs} UAVs, BM, {summary['steps']} rounds, {args.backend}: flight "
        f"{f['flight_wall_s']:.0f} s wall = {vehicle_s / 60:.1f} min of vehicle time; "
        f"{f['decisions']} photos, overhead {f['bridge_overhead_ms']['mean']:.1f} ms mean, "
        f"{f['bridge_overhead_ms']['max']:.1f} ms max"
    )
    flying = [s for s in samples if s[2] > 0]  # while the stubs ran
    first = flying[max(1, len(flying) // 10)]
    last = flying[-1]
    hours = (last[0] - first[0]) * args.speedup / 3600.0
    wall = f["flight_wall_s"]
    for uav, (down, up) in enumerate(rates):
        print(f"UAV {uav}: {down / wall:6.1f} msg/s from the vehicle, {up / wall:5.1f} msg/s to it")
    for name, i in (("fly", 1), ("stubs", 2)):
        growth = (last[i] - first[i]) / 1024.0
        print(
            f"{name:5s}: {first[i] / 1024:.1f} MiB after a tenth, {last[i] / 1024:.1f} MiB at "
            f"the end: {growth:+.1f} MiB, {growth / hours if hours else 0:+.1f} MiB per "
            "vehicle hour"
        )


if __name__ == "__main__":
    main()
