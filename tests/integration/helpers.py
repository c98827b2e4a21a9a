"""What the integration tests share: the SITL settings from the environment, the
vehicles of a test (SITL process + monitor), and the ``uavsense`` command lines.

See :mod:`tests.integration.conftest` for how the suite is switched on.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tests.integration.monitor import COPTER_MODES, Monitor
from tests.integration.sitl_process import Home, SitlInstance, homes_around, start_sitl, stop_all

SITL_ENV = "UAVSENSE_ARDUCOPTER_SITL"
DEFAULTS_ENV = "UAVSENSE_ARDUCOPTER_DEFAULTS"
SPEEDUP_ENV = "UAVSENSE_ARDUCOPTER_SPEEDUP"

ROOT = Path(__file__).resolve().parents[2]
QUICKSTART = ROOT / "missions" / "configs" / "quickstart.toml"
# The quickstart's field anchor (the mission default, field.origin_*): the SW corner.
ANCHOR = Home(47.397742, 8.545594, 488.0)
LANDED_S = 180.0  # wall seconds a vehicle may take to come down and disarm


def sitl_binary() -> Path:
    return Path(os.environ[SITL_ENV]).expanduser().resolve()


def sitl_defaults() -> Path:
    given = os.environ.get(DEFAULTS_ENV)
    return Path(given).expanduser().resolve() if given else sitl_binary().parent / "copter.parm"


def sitl_speedup() -> float:
    return float(os.environ.get(SPEEDUP_ENV, "5"))


@dataclass
class Copter:
    """One SITL vehicle of a test, with its monitor (None until it booted)."""

    sitl: SitlInstance
    monitor: Monitor | None = None

    @property
    def url(self) -> str:
        return self.sitl.url

    def watch(self, timeout_s: float = 30.0) -> Monitor:
        """The monitor on SERIAL1, connected once the vehicle booted."""
        if self.monitor is None:
            self.sitl.wait_port(self.sitl.serial_port(1), timeout_s)
            self.monitor = Monitor(self.sitl.serial_port(1), self.sitl.system_id)
        return self.monitor

    def land_if_flying(self) -> None:
        """A vehicle a failed test left in the air lands (LAND) and disarms, so that
        the next test starts on the ground."""
        m = self.watch()
        state = m.state
        if state is not None and state.armed:
            m.set_mode(COPTER_MODES["LAND"])
            m.wait_armed(False, LANDED_S, since=m.mark() - 1)

    def close(self) -> None:
        if self.monitor is not None:
            self.monitor.close()
            self.monitor = None


@dataclass
class Fleet:
    """SITL vehicles started for a module; stopped by :meth:`stop`."""

    copters: list[Copter] = field(default_factory=list)

    def __getitem__(self, i: int) -> Copter:
        return self.copters[i]

    def __len__(self) -> int:
        return len(self.copters)

    @property
    def urls(self) -> list[str]:
        return [c.url for c in self.copters]

    def stop(self) -> None:
        for c in self.copters:
            c.close()
        stop_all([c.sitl for c in self.copters])


def start_fleet(folder: Path, n: int, *, boot: bool = True) -> Fleet:
    """``n`` fresh SITL vehicles in ``folder``: homes 4 m apart eastwards from the
    field anchor, system ids 1…n; booted and watched unless ``boot=False``."""
    sitls = start_sitl(
        sitl_binary(),
        sitl_defaults(),
        folder,
        homes_around(ANCHOR, n),
        speedup=sitl_speedup(),
        wait_for_client=not boot,  # booted here: no stall when boot()'s client leaves
    )
    fleet = Fleet([Copter(s) for s in sitls])
    try:
        if boot:
            for c in fleet.copters:
                c.sitl.boot()
                c.watch()
    except BaseException:
        fleet.stop()
        raise
    return fleet


# -- the command line ----------------------------------------------------------------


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


def print_flight(label: str, facts: dict[str, Any], wall_s: float) -> None:
    """Figures for the report (pytest -s, or -rA)."""
    f, err = facts.get("flight_s") or {}, facts.get("arrival_error_m") or {}
    print(
        f"\n{label}: wall {wall_s:.1f} s, {facts.get('decisions')} decisions, flight_s per "
        f"decision mean {f.get('mean', float('nan')):.2f} s max {f.get('max', float('nan')):.2f}"
        f" s, arrival error mean {err.get('mean', float('nan')):.3f} m "
        f"(speed-up {sitl_speedup():g}); vehicles: {facts.get('vehicles')}"
    )
