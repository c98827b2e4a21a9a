"""The environment variables that switch the integration suite on, per autopilot.

Only ``os`` here: the suite's ``conftest`` reads them on every ``pytest`` run, and
must not import pymavlink (the monitor sets ``MAVLINK20`` before its import).
"""

from __future__ import annotations

import os

ARDUCOPTER_ENV = "UAVSENSE_ARDUCOPTER_SITL"
ARDUCOPTER_DEFAULTS_ENV = "UAVSENSE_ARDUCOPTER_DEFAULTS"
ARDUCOPTER_SPEEDUP_ENV = "UAVSENSE_ARDUCOPTER_SPEEDUP"
PX4_ENV = "UAVSENSE_PX4_SITL"
PX4_SPEEDUP_ENV = "UAVSENSE_PX4_SPEEDUP"
SWITCHES = {"arducopter": ARDUCOPTER_ENV, "px4": PX4_ENV}


def available() -> list[str]:
    """The autopilots whose switch is set, in :data:`SWITCHES` order."""
    return [name for name, env in SWITCHES.items() if os.environ.get(env)]
