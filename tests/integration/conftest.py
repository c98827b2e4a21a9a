"""The integration suite against real autopilots' SITL: opt-in, per autopilot.

Each autopilot's tests run only when its switch names its simulator; with neither
set, nothing here is collected, so a plain ``pytest`` has nothing to skip::

    UAVSENSE_ARDUCOPTER_SITL=/path/to/arducopter pytest -m sitl
    UAVSENSE_PX4_SITL=/path/to/px4/bin/px4 pytest -m sitl

- ``UAVSENSE_ARDUCOPTER_SITL``: an ArduCopter SITL binary (built from ArduPilot,
  ``build/sitl/bin/arducopter``). ``UAVSENSE_ARDUCOPTER_DEFAULTS`` names its default
  parameters (ArduPilot's ``Tools/autotest/default_params/copter.parm``; default:
  ``copter.parm`` beside the binary), ``UAVSENSE_ARDUCOPTER_SPEEDUP`` its clock's
  speed-up (default 5: the vehicle lives five seconds per wall second, which a 2-core
  machine keeps up with for two vehicles and the flight).
- ``UAVSENSE_PX4_SITL``: a PX4 SITL executable (``build/px4_sitl_default/bin/px4``,
  with the ROMFS ``etc/`` beside its ``bin/``); its SIH quadrotor needs no external
  simulator. ``UAVSENSE_PX4_SPEEDUP`` sets ``PX4_SIM_SPEED_FACTOR`` (default 2: twice
  real time; PX4's start-up script stretches its link-loss timeouts to match).

The tests are parametrised by the ``autopilot`` fixture (every test runs on each
autopilot switched on; a ``test_px4_*.py`` would be PX4's own). They fly the real
command line (``python -m missions.cli``) in subprocesses and watch the vehicles
through a second MAVLink client (:mod:`tests.integration.monitor`) on another port of
each vehicle.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

import pytest

from tests.integration.switches import available

if TYPE_CHECKING:
    from tests.integration.fleet import Autopilot, Fleet

_AVAILABLE = available()
# Opt-in: what has no simulator is not collected (nothing skipped).
collect_ignore_glob = [] if _AVAILABLE else ["test_*.py"]
if "px4" not in _AVAILABLE:
    collect_ignore_glob.append("test_px4_*.py")


@pytest.fixture(scope="module", params=_AVAILABLE)
def autopilot(request: pytest.FixtureRequest) -> Autopilot:
    """Each autopilot whose switch is set, in turn."""
    from tests.integration.fleet import autopilot as settings

    return settings(request.param)


@pytest.fixture(scope="module")
def start_vehicles(
    autopilot: Autopilot, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Callable[..., Fleet]]:
    """``start_vehicles(n, boot=True)``: ``n`` fresh simulated vehicles of
    ``autopilot`` (homes 4 m apart eastwards from the field anchor; ArduCopter:
    system ids 1…n, PX4: instance + 1 on the first free instances), booted and
    watched unless ``boot=False``. A test may stop its own with
    ``Fleet.stop()``; whatever is still running at the end of the module is stopped
    then."""
    from tests.integration.fleet import start_fleet

    started: list[Fleet] = []

    def start(n: int = 1, *, boot: bool = True) -> Fleet:
        fleet = start_fleet(autopilot, tmp_path_factory.mktemp(autopilot.name), n, boot=boot)
        started.append(fleet)
        return fleet

    yield start
    for fleet in started:
        fleet.stop()
