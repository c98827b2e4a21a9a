"""``uavsense doctor`` against a freshly started ArduCopter SITL."""

from __future__ import annotations

import re
import sys
import time
from collections.abc import Callable, Iterator

import pytest

from tests.integration.helpers import Fleet, described, run_cli, sitl_speedup

pytestmark = pytest.mark.sitl

# From the first connection to "nothing missing", at most: 150 s of vehicle time (the
# EKF takes 30–40 s to accept the GPS) and 20 s of the machine's.
READY_S = 150.0 / sitl_speedup() + 20.0


@pytest.fixture(scope="module")
def fresh(start_copters: Callable[..., Fleet]) -> Iterator[Fleet]:
    """One SITL no client has connected to yet: doctor is the first, and boots it."""
    fleet = start_copters(1, boot=False)
    yield fleet
    fleet.stop()


def doctor(url: str) -> tuple[int, str]:
    res = run_cli([sys.executable, "-m", "missions.cli", "doctor", url], timeout_s=60)
    assert "Traceback" not in res.stderr, described(res)
    return res.returncode, res.stdout


def test_doctor_sees_a_fresh_arducopter_become_ready(fresh: Fleet) -> None:
    """Re-run until ready: home, a 3-D fix and "nothing missing" (exit 0) within
    :data:`READY_S` of the boot (the EKF needs 30–40 s of vehicle time for GPS)."""
    t0 = time.monotonic()
    runs, code, out = 0, -1, ""
    while time.monotonic() - t0 < READY_S:
        runs += 1
        code, out = doctor(fresh.urls[0])
        if code == 0:
            break
    took_s = time.monotonic() - t0
    print(f"\ndoctor: ready after {took_s:.1f} s wall, {runs} runs:\n{out}")
    assert code == 0 and "nothing missing" in out, (
        f"not ready after {took_s:.0f} s ({runs} runs); the last report:\n{out}"
    )
    assert re.search(r"^home: [-\d.]+, [-\d.]+", out, re.M), out
    fix = re.search(r"^gps: fix type (\d+)", out, re.M)
    assert fix is not None and int(fix.group(1)) >= 3, f"no 3-D fix reported:\n{out}"
    assert re.search(r"\bardupilot\b", out, re.I), out


def test_doctor_reports_the_arducopter_firmware_version(fresh: Fleet) -> None:
    """A ``firmware:`` line with the version the autopilot's AUTOPILOT_VERSION says."""
    _, out = doctor(fresh.urls[0])  # boots the SITL if this test runs alone
    version = fresh[0].watch().firmware_version()
    lines = [line for line in out.splitlines() if line.startswith("firmware:")]
    assert lines, f"no firmware: line in doctor's report (the autopilot runs {version}):\n{out}"
    assert version in lines[0], f"the autopilot runs {version}; doctor says {lines[0]!r}"
