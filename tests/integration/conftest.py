"""The integration suite against a real ArduCopter SITL: opt-in.

It runs only when ``UAVSENSE_ARDUCOPTER_SITL`` names an ArduCopter SITL binary (built
from ArduPilot, ``build/sitl/bin/arducopter``); without it none of its tests is
collected, so a plain ``pytest`` has nothing to skip::

    UAVSENSE_ARDUCOPTER_SITL=/path/to/arducopter pytest -m sitl

``UAVSENSE_ARDUCOPTER_DEFAULTS`` names its default parameters (ArduPilot's
``Tools/autotest/default_params/copter.parm``; default: ``copter.parm`` beside the
binary), ``UAVSENSE_ARDUCOPTER_SPEEDUP`` its clock's speed-up (default 5: the vehicle
lives five seconds per wall second, which a 2-core machine keeps up with for two
vehicles and the flight).

The tests fly the real command line (``python -m missions.cli``) in subprocesses and
watch the vehicles through a second MAVLink client (:mod:`tests.integration.monitor`)
on another serial port of each SITL (:mod:`tests.integration.sitl_process`).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    from tests.integration.helpers import Fleet

if not os.environ.get("UAVSENSE_ARDUCOPTER_SITL"):
    collect_ignore_glob = ["test_*.py"]  # opt-in: nothing collected, nothing skipped


@pytest.fixture(scope="session")
def start_copters(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Callable[..., Fleet]]:
    """``start_copters(n, boot=True)``: ``n`` fresh SITL vehicles (homes 4 m apart
    eastwards from the field anchor, system ids 1…n), booted and watched unless
    ``boot=False``. A module stops its own with ``Fleet.stop()``; whatever is still
    running at the end of the session is stopped then."""
    from tests.integration.helpers import start_fleet

    started: list[Fleet] = []

    def start(n: int = 1, *, boot: bool = True) -> Fleet:
        fleet = start_fleet(tmp_path_factory.mktemp("sitl"), n, boot=boot)
        started.append(fleet)
        return fleet

    yield start
    for fleet in started:
        fleet.stop()
