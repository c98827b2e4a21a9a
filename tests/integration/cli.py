"""The ``uavsense`` command lines the integration tests run, and what they leave in a
run folder: shared by the ArduCopter and the PX4 suites."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
QUICKSTART = ROOT / "missions" / "configs" / "quickstart.toml"


def fly_command(
    urls: Sequence[str], backend: str, out: Path, *, steps: int, extra: Sequence[str] = ()
) -> list[str]:
    """``uavsense fly`` of the quickstart mission on ``urls`` (two or more: BM sharing)."""
    cmd = [
        sys.executable, "-m", "missions.cli", "fly", str(QUICKSTART),
        "--set", f"vehicle.connect={','.join(urls)}", "--backend", backend,
        "--out", str(out), "--no-plots", "--set", f"mission.steps={steps}",
    ]  # fmt: skip
    if len(urls) > 1:
        cmd += ["--set", f"team.uavs={len(urls)}", "--set", "team.sharing='bm'"]
    return [*cmd, *extra]


def replay_command(source: Path, out: Path, *extra: str) -> list[str]:
    """``uavsense replay`` of a log or run folder into ``out`` (no plots)."""
    return [sys.executable, "-m", "missions.cli", "replay", str(source), "--out", str(out),
            "--no-plots", *extra]  # fmt: skip


def doctor_command(url: str, *extra: str) -> list[str]:
    return [sys.executable, "-m", "missions.cli", "doctor", url, *extra]


def run_cli(cmd: Sequence[str], timeout_s: float) -> subprocess.CompletedProcess[str]:
    """Run a command line to its end (``timeout_s`` at most), from the repository."""
    return subprocess.run(
        list(cmd), cwd=ROOT, capture_output=True, text=True, timeout=timeout_s, check=False
    )


def start_cli(cmd: Sequence[str], log: Path) -> subprocess.Popen[bytes]:
    """Start a command line in a session of its own (so that a Ctrl-C can be sent
    to its process group as a terminal does), output into ``log``."""
    with open(log, "wb") as out:
        return subprocess.Popen(
            list(cmd), cwd=ROOT, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )


def stop_cli(proc: subprocess.Popen[bytes]) -> None:
    """Make sure a started command line is gone (a failed test's)."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)


def described(res: subprocess.CompletedProcess[str]) -> str:
    return f"exit {res.returncode}\n--- stdout\n{res.stdout}\n--- stderr\n{res.stderr}"


def summary(out: Path) -> dict[str, Any]:
    result: dict[str, Any] = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    return result


def flight_rows(out: Path) -> list[dict[str, str]]:
    """The rows of ``flight.csv`` written so far (none before it exists)."""
    path = out / "flight.csv"
    if not path.exists():
        return []
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def wait_rows(out: Path, n: int, proc: subprocess.Popen[bytes], timeout_s: float) -> None:
    """Until ``flight.csv`` has ``n`` rows, while the command still runs."""
    deadline = time.monotonic() + timeout_s
    while len(flight_rows(out)) < n:
        assert proc.poll() is None, f"fly exited with {proc.returncode} before {n} arrivals"
        assert time.monotonic() < deadline, f"fewer than {n} arrivals within {timeout_s:.0f} s"
        time.sleep(0.2)


def print_flight(label: str, facts: dict[str, Any], wall_s: float, clock: str) -> None:
    """Figures for the report (pytest -s, or -rA); ``clock`` says how fast the
    vehicle's time ran."""
    f, err = facts.get("flight_s") or {}, facts.get("arrival_error_m") or {}
    print(
        f"\n{label}: wall {wall_s:.1f} s, {facts.get('decisions')} decisions, flight_s per "
        f"decision mean {f.get('mean', float('nan')):.2f} s max {f.get('max', float('nan')):.2f}"
        f" s, arrival error mean {err.get('mean', float('nan')):.3f} m "
        f"({clock}); vehicles: {facts.get('vehicles')}"
    )
