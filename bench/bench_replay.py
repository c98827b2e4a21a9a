"""Replay benchmarks: time of a real log's replay, and memory against a log's length.

    python bench/bench_replay.py                 # the survey .tlog, then a 1-hour stub log
    python bench/bench_replay.py --hours 0.25    # a shorter long log (quicker)
    python bench/bench_replay.py --skip-long     # the survey only

1. ``uavsense replay`` of the shipped ArduCopter survey ``.tlog`` over the shipped
   terrain (the command as a user runs it: start-up, reading, mapping, plots), and the
   read and the replay loop alone. Target (issue 10): a few seconds.
2. A long ``.tlog`` recorded from a stub: ``uavsense fly`` on a stub vehicle at speed-up
   20 until the vehicle's clock has flown ``--hours`` (its tlog is that long a flight);
   then, each in a fresh process, the peak memory of reading the whole log and of
   reading its first tenth, and of replaying the run folder. Streaming: the peaks do
   not grow with the log's length.
"""

from __future__ import annotations

import argparse
import importlib
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SURVEY = ROOT / "tests" / "data" / "logs" / "arducopter-sitl-survey.tlog"
TERRAIN = ROOT / "missions" / "data" / "neon-osbs029-10cm.tif"
LONG_MISSION = """
[mission]
name = "long-log"
steps = {steps}
[lattice]
horizontal = 9
[vehicle]
backend = "pymavlink"
speedup = 20
stub_battery_endurance_s = 10800  # a one-hour flight on one battery
"""


def _work(what: str, path: str) -> dict:
    from missions.replay.plan import plan_replay
    from missions.replay.run import run_replay
    from missions.replay.scan import scan_log

    if what == "read":
        scan = scan_log(path)
        return {"samples": scan.samples, "records": scan.stats.get("records")}
    with tempfile.TemporaryDirectory() as tmp:
        summary = run_replay(plan_replay(path), Path(tmp) / "out", plots=False)
    return {"steps": summary["steps"], "complete": summary["replay"]["complete"]}


def _measure(what: str, path: str, traced: str) -> None:
    """In this (fresh) process: read or replay ``path``; print its time or, traced, the
    peak of the Python memory it allocated (imports done before, so not counted)."""
    import tracemalloc

    sys.path.insert(0, str(ROOT))
    # everything imported before the measurement (pymavlink's dialect alone is 18 MiB)
    for name in ("mavlink_bridge.logs.tlog", "mavlink_bridge.logs.dataflash",
                 "missions.replay.plan", "missions.replay.run", "missions.report"):  # fmt: skip
        importlib.import_module(name)

    if traced == "yes":
        tracemalloc.start()
    t0 = time.perf_counter()
    facts = _work(what, path)
    facts["s"] = time.perf_counter() - t0
    if traced == "yes":
        facts["python_peak_mb"] = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
    facts["max_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps(facts))


def _fresh(what: str, path: Path, *, traced: bool = False) -> dict:
    cmd = [sys.executable, __file__, "--measure", what, str(path), "yes" if traced else "no"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def survey() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "missions.cli", "replay", str(SURVEY), "--terrain",
               str(TERRAIN), "--out", str(Path(tmp) / "run")]  # fmt: skip
        t0 = time.perf_counter()
        out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t0
        replay = json.loads((Path(tmp) / "run" / "replay.json").read_text())
    print(out.stdout.rstrip())
    print(f"survey .tlog, the whole command (plots included): {wall:.2f} s")
    read, loop = _fresh("read", SURVEY), _fresh("replay", SURVEY)
    print(f"  reading it: {read['s']:.2f} s ({read['records']} records, {read['samples']} "
          f"samples); read + replay without plots: {loop['s']:.2f} s")  # fmt: skip
    log = replay["logs"][0]
    print(
        f"  replay.json: {replay['photos']} photos by {replay['rule']}, "
        f"{log['duration_s']:.1f} s, {log['samples']} samples, {len(log['gaps'])} gaps"
    )


def _long_run(hours: float, folder: Path) -> Path:
    steps = int(hours * 3600 / 5.0)  # a step is about 5 s of vehicle time
    cfg = folder / "long.toml"
    cfg.write_text(LONG_MISSION.format(steps=steps), encoding="utf-8")
    out = folder / "run"
    t0 = time.perf_counter()
    cmd = [sys.executable, "-m", "missions.cli", "fly", str(cfg), "--out", str(out), "--no-plots"]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"the long flight failed:\n{done.stdout}{done.stderr}")
    print(f"flew {steps} steps on a stub at 20x in {time.perf_counter() - t0:.0f} s")
    return out


def _vehicle_hours(tlog: Path) -> float:
    sys.path.insert(0, str(ROOT))
    from mavlink_bridge.dialect import mavlink2_connection

    log = mavlink2_connection(str(tlog))
    last = 0
    while (m := log.recv_match(type="GLOBAL_POSITION_INT")) is not None:
        last = m.time_boot_ms
    log.close()
    return last / 3.6e6


def long_log(hours: float) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        run = _long_run(hours, Path(tmp))
        tlog = run / "flight_0.tlog"
        tenth = Path(tmp) / "tenth.tlog"
        data = tlog.read_bytes()
        tenth.write_bytes(data[: len(data) // 10])
        print(f"the log: {len(data) / 2**20:.1f} MiB, {_vehicle_hours(tlog):.2f} h of "
              "vehicle time")  # fmt: skip
        for label, path, what in [("whole log, read", tlog, "read"),
                                  ("first tenth, read", tenth, "read"),
                                  ("run folder, replayed", run, "replay")]:  # fmt: skip
            m, mem = _fresh(what, path), _fresh(what, path, traced=True)
            peak, rss = mem["python_peak_mb"], m["max_rss_mb"]
            print(f"  {label}: {m['s']:.1f} s; peak of Python allocations {peak:.2f} MiB, "
                  f"max RSS {rss:.0f} MiB")  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--hours", type=float, default=1.0, help="vehicle time of the long log")
    p.add_argument("--skip-long", action="store_true")
    p.add_argument("--measure", nargs=3, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.measure:
        _measure(*args.measure)
        return
    survey()
    if not args.skip_long:
        long_log(args.hours)


if __name__ == "__main__":
    main()
