"""A bad radio: ``uavsense fly`` with 4 UAVs on stubs over a clean link and over one
that loses packets and delays them, with each backend.

    python bench/bench_radio.py                      # 20 % loss each way, 100 ms each way
    python bench/bench_radio.py --loss 0.3 --latency-s 0.2 --steps 20

Prints, per backend and link: the flight's wall time, the mean and p95 time per decision
(target sent → arrival detected) and the mean bridge overhead, then the slowdown of
the bad link over the clean one. The stubs run at ``--speedup``; their losses are
seeded by the mission's seed, so a rerun meets the same ones.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
MISSION = "missions/configs/table2-real-team.toml"


def fly(backend: str, steps: int, speedup: float, loss: float, latency_s: float) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        cmd = [
            sys.executable, "-m", "missions.cli", "fly", str(ROOT / MISSION), "--out", str(out),
            "--no-plots", "--backend", backend, "--set", f"mission.steps={steps}",
            "--set", "team.sharing='bm'", "--set", f"vehicle.speedup={speedup}",
            "--set", f"vehicle.stub_link_loss={loss}",
            "--set", f"vehicle.stub_link_latency_s={latency_s}",
        ]  # fmt: skip
        res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        if res.returncode != 0:
            sys.exit(f"{' '.join(cmd)}: exit {res.returncode}\n{res.stdout}{res.stderr}")
        flight: dict[str, Any] = json.loads((out / "summary.json").read_text())["flight"]
    return flight


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--loss", type=float, default=0.2, help="packet loss each way")
    ap.add_argument("--latency-s", type=float, default=0.1, help="delay each way")
    ap.add_argument("--steps", type=int, default=10, help="rounds after step 0")
    ap.add_argument("--speedup", type=float, default=8.0, help="stubs' clock / wall clock")
    ap.add_argument("--backend", choices=("mavsdk", "pymavlink"), action="append")
    args = ap.parse_args()
    bad = f"{args.loss:.0%} loss, {1e3 * args.latency_s:g} ms"
    print(f"4 UAVs, BM, {args.steps} rounds, stubs at {args.speedup:g}x; bad link: {bad} each way")
    for backend in args.backend or ["pymavlink", "mavsdk"]:
        runs = {
            "clean": fly(backend, args.steps, args.speedup, 0.0, 0.0),
            "bad": fly(backend, args.steps, args.speedup, args.loss, args.latency_s),
        }
        for name, f in runs.items():
            print(
                f"{backend:9s} {name:5s}: flight {f['flight_wall_s']:6.1f} s, per decision "
                f"{f['flight_s']['mean']:.3f} s mean, {f['flight_s']['p95']:.3f} s p95, "
                f"overhead {f['bridge_overhead_ms']['mean']:.1f} ms mean"
            )
        clean, slow = runs["clean"], runs["bad"]
        print(
            f"{backend:9s} slowdown: flight x{slow['flight_wall_s'] / clean['flight_wall_s']:.2f}, "
            f"per decision x{slow['flight_s']['mean'] / clean['flight_s']['mean']:.2f}"
        )


if __name__ == "__main__":
    main()
