"""``uavsense doctor`` against a freshly started autopilot."""

from __future__ import annotations

import re
import time
from collections.abc import Callable, Iterator

import pytest

from tests.integration.cli import described, doctor_command, run_cli
from tests.integration.fleet import Autopilot, Fleet

pytestmark = pytest.mark.sitl


@pytest.fixture(scope="module")
def fresh(start_vehicles: Callable[..., Fleet]) -> Iterator[Fleet]:
    """One vehicle no client has connected to yet: doctor is the first (and boots an
    ArduCopter SITL, which waits for its first client)."""
    fleet = start_vehicles(1, boot=False)
    yield fleet
    fleet.stop()


def doctor(url: str) -> tuple[int, str]:
    res = run_cli(doctor_command(url), timeout_s=60)
    assert "Traceback" not in res.stderr, described(res)
    return res.returncode, res.stdout


def test_doctor_sees_a_fresh_vehicle_become_ready(fresh: Fleet, autopilot: Autopilot) -> None:
    """Re-run until ready: home, a 3-D fix and "nothing missing" (exit 0) within the
    autopilot's start-up time (ArduCopter's EKF needs 30–40 s of vehicle time for GPS)."""
    t0 = time.monotonic()
    runs, code, out = 0, -1, ""
    while time.monotonic() - t0 < autopilot.ready_s:
        runs += 1
        code, out = doctor(fresh.urls[0])
        if code == 0:
            break
    took_s = time.monotonic() - t0
    print(f"\ndoctor ({autopilot.name}): ready after {took_s:.1f} s wall, {runs} runs:\n{out}")
    assert code == 0 and "nothing missing" in out, (
        f"not ready after {took_s:.0f} s ({runs} runs); the last report:\n{out}"
    )
    assert re.search(r"^home: [-\d.]+, [-\d.]+", out, re.M), out
    fix = re.search(r"^gps: fix type (\d+)", out, re.M)
    assert fix is not None and int(fix.group(1)) >= 3, f"no 3-D fix reported:\n{out}"
    assert re.search(rf"\b{autopilot.firmware}\b", out, re.I), out


def test_doctor_reports_the_firmware_version(fresh: Fleet) -> None:
    """A ``firmware:`` line with the version the autopilot's AUTOPILOT_VERSION says."""
    _, out = doctor(fresh.urls[0])  # boots an ArduCopter SITL if this test runs alone
    version = fresh[0].watch().firmware_version()
    lines = [line for line in out.splitlines() if line.startswith("firmware:")]
    assert lines, f"no firmware: line in doctor's report (the autopilot runs {version}):\n{out}"
    assert version in lines[0], f"the autopilot runs {version}; doctor says {lines[0]!r}"
