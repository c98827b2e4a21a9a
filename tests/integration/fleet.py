"""The vehicles of an integration test, for either autopilot: the simulator settings
from the environment, the simulator processes, and a monitor on each vehicle.

See :mod:`tests.integration.conftest` for how the suite is switched on.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from mavlink_bridge.modes import Flavour
from tests.integration import arducopter_sitl, px4_sitl
from tests.integration.monitor import Monitor
from tests.integration.sitl_common import Home, homes_around, stop_all
from tests.integration.switches import (
    ARDUCOPTER_DEFAULTS_ENV,
    ARDUCOPTER_ENV,
    ARDUCOPTER_SPEEDUP_ENV,
    PX4_ENV,
    PX4_SPEEDUP_ENV,
    SWITCHES,
)

# The quickstart's field anchor (the mission default, field.origin_*): the SW corner.
ANCHOR = Home(47.397742, 8.545594, 488.0)
LANDED_S = 180.0  # wall seconds a vehicle may take to come down and disarm


def _path(env: str) -> Path:
    return Path(os.environ[env]).expanduser().resolve()


@dataclass(frozen=True)
class Autopilot:
    """What the tests need to know of one autopilot family.

    Attributes
    ----------
    name : {"arducopter", "px4"}
    flavour : {"ardupilot", "px4"}
        How it numbers its modes.
    firmware : str
        What ``doctor`` calls it.
    guided_mode, pilot_mode : str
        The mode that flies our targets; the one "the pilot" switches to.
    speedup : float
        How many vehicle seconds pass in a wall second.
    ready_s : float
        Wall seconds from start to ready to arm, at most.
    """

    name: str
    flavour: Flavour
    firmware: str
    guided_mode: str
    pilot_mode: str
    speedup: float
    ready_s: float

    @property
    def clock(self) -> str:
        return "real time" if self.speedup == 1 else f"speed-up {self.speedup:g}"


def autopilot(name: str) -> Autopilot:
    """The :class:`Autopilot` ``name`` with the speed-up its environment sets."""
    if name == "arducopter":
        speedup = float(os.environ.get(ARDUCOPTER_SPEEDUP_ENV, "5"))
        # The EKF takes 30–40 s of vehicle time to accept the GPS; 150 s is ample.
        return Autopilot(name, "ardupilot", "ardupilot", "GUIDED", "LOITER", speedup,
                         150.0 / speedup + 20.0)  # fmt: skip
    if name == "px4":
        # Twice real time: half the suite's wall time, and PX4's start-up script
        # stretches its link-loss timeouts to match.
        speedup = float(os.environ.get(PX4_SPEEDUP_ENV, "2"))
        # SIH's EKF has a position within ~10 s of the start.
        return Autopilot(name, "px4", "px4", "OFFBOARD", "HOLD", speedup, 40.0 / speedup + 10.0)
    raise ValueError(f"no autopilot {name!r}: {sorted(SWITCHES)}")


Process = arducopter_sitl.SitlInstance | px4_sitl.Px4Instance


@dataclass
class SimVehicle:
    """One simulated vehicle of a test, with its monitor (None until asked for)."""

    process: Process
    flavour: Flavour
    monitor: Monitor | None = None

    @property
    def url(self) -> str:
        """Where ``uavsense`` connects."""
        return self.process.url

    def watch(self, timeout_s: float = 30.0) -> Monitor:
        """The monitor: on SERIAL1 of an ArduCopter once it booted, on PX4's GCS link."""
        if self.monitor is None:
            p = self.process
            if isinstance(p, arducopter_sitl.SitlInstance):
                p.wait_port(p.serial_port(1), timeout_s)
                url = f"tcp:127.0.0.1:{p.serial_port(1)}"
            else:
                url = p.monitor_url
            self.monitor = Monitor(url, p.system_id, flavour=self.flavour, timeout_s=timeout_s)
        return self.monitor

    def land_if_flying(self) -> None:
        """A vehicle a failed test left in the air lands (LAND) and disarms, so that
        the next test starts on the ground."""
        m = self.watch()
        state = m.state
        if state is not None and state.armed:
            m.set_mode("LAND")
            m.wait_armed(False, LANDED_S, since=m.mark() - 1)

    def close(self) -> None:
        if self.monitor is not None:
            self.monitor.close()
            self.monitor = None


@dataclass
class Fleet:
    """Simulated vehicles started for a test or a module; stopped by :meth:`stop`."""

    autopilot: Autopilot
    vehicles: list[SimVehicle] = field(default_factory=list)

    def __getitem__(self, i: int) -> SimVehicle:
        return self.vehicles[i]

    def __len__(self) -> int:
        return len(self.vehicles)

    @property
    def urls(self) -> list[str]:
        return [v.url for v in self.vehicles]

    def stop(self) -> None:
        for v in self.vehicles:
            v.close()
        stop_all([v.process for v in self.vehicles])


def _start(ap: Autopilot, folder: Path, homes: Sequence[Home], boot: bool) -> list[Process]:
    if ap.name == "px4":
        return list(px4_sitl.start_px4(_path(PX4_ENV), folder, homes, speed_factor=ap.speedup))
    binary = _path(ARDUCOPTER_ENV)
    given = os.environ.get(ARDUCOPTER_DEFAULTS_ENV)
    defaults = Path(given).expanduser().resolve() if given else binary.parent / "copter.parm"
    sitls = arducopter_sitl.start_sitl(
        binary, defaults, folder, homes, speedup=ap.speedup,
        wait_for_client=not boot,  # booted here: no stall when boot()'s client leaves
    )  # fmt: skip
    return list(sitls)


def start_fleet(ap: Autopilot, folder: Path, n: int, *, boot: bool = True) -> Fleet:
    """``n`` fresh vehicles of autopilot ``ap`` in ``folder``: homes 4 m apart
    eastwards from the field anchor, system ids 1…n (PX4: instance + 1, on the first
    free instances); booted and watched unless
    ``boot=False`` (an ArduCopter SITL then waits for its first client; PX4 boots
    anyway)."""
    fleet = Fleet(
        ap, [SimVehicle(p, ap.flavour) for p in _start(ap, folder, homes_around(ANCHOR, n), boot)]
    )
    try:
        if boot:
            for v in fleet.vehicles:
                if isinstance(v.process, arducopter_sitl.SitlInstance):
                    v.process.boot()
                v.watch()
    except BaseException:
        fleet.stop()
        raise
    return fleet
