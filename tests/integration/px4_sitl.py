"""PX4 SITL processes (the SIH quadrotor, no external simulator) for the integration
suite: started, found, stopped.

:func:`start_px4` starts one ``px4`` process per home, on the first free instance
numbers. Instance ``i`` (``-i i``) is system ``i + 1`` and speaks MAVLink on UDP:

- its offboard (API) link sends to ``14540 + i`` on loopback: the flight's port
  (``udpin://127.0.0.1:14540+i``);
- its GCS link listens on ``18570 + i`` and answers whoever spoke to it first: the
  monitor's port (``udpout:127.0.0.1:18570+i``).

Each runs in a scratch folder: ``w/`` is its ``-w`` working folder (parameters,
dataman, and the ULogs PX4 writes, ``w/log/<date>/<time>.ulg``: from the start to the
first disarm, then one per arming),
``sitl.log`` its output. PX4's start-up script calls its commands as ``px4-<name>``
programs on the ``PATH``, links to the one ``px4`` executable; a copy of PX4 whose
``px4-*`` files are not links (an archive that flattened them) cannot run them, so
each process gets a ``bin/`` of its own with real links, first on its ``PATH``.

Each process is started directly (no shell), so the PID held is PX4's own;
:meth:`Px4Instance.stop` sends it SIGTERM, then SIGKILL after a timeout.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import socket
import subprocess
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from tests.integration.sitl_common import (
    Home,
    SimProcess,
    SitlError,
    homes_around,
    port_free,
    spawn,
    start_each,
    stop_all,
)

__all__ = ["Home", "Px4Instance", "SitlError", "homes_around", "running", "start_px4", "stop_all"]

_MAX_INSTANCE = 10  # from 10 on, PX4 sends every offboard link to 14549
_STARTED_S = 30.0  # from start to "Startup script returned successfully"
_READY = "Startup script returned successfully"
# UDP ports of instance i: offboard link, payload, gimbal, GCS link, SIH display,
# and the flight's own (where the offboard link sends).
_PORTS = (14580, 14280, 13030, 18570, 19450, 14540)


@dataclass
class Px4Instance(SimProcess):
    """One running PX4 SITL process.

    Attributes
    ----------
    instance : int
        PX4's ``-i``.
    home : Home
    folder : Path
        Its scratch folder (``w/`` its working folder, ``sitl.log`` its output).
    process : subprocess.Popen
    """

    instance: int
    home: Home
    folder: Path
    process: subprocess.Popen[bytes]
    what: ClassVar[str] = "PX4 SITL"

    @property
    def system_id(self) -> int:
        return self.instance + 1  # PX4's start-up script sets MAV_SYS_ID so

    @property
    def url(self) -> str:
        """The URL ``uavsense`` connects to (the offboard link's)."""
        return f"udpin://127.0.0.1:{14540 + self.instance}"

    @property
    def monitor_url(self) -> str:
        """pymavlink's connection string for the GCS link."""
        return f"udpout:127.0.0.1:{18570 + self.instance}"

    @property
    def workdir(self) -> Path:
        return self.folder / "w"

    def onboard_logs(self) -> list[Path]:
        """The ULog files PX4 wrote so far, oldest first (SITL's ``SDLOG_MODE`` 1: the
        first from the start to the first disarm, then one per arming)."""
        return sorted((self.workdir / "log").glob("*/*.ulg"))


def check_binary(binary: Path) -> Path:
    """The ROMFS (``etc/`` beside ``bin/``) of the PX4 executable ``binary``.

    Raises
    ------
    SitlError
        No executable there, or no start-up script beside it.
    """
    if not binary.is_file() or not os.access(binary, os.X_OK):
        raise SitlError(f"no executable PX4 SITL binary at {binary}")
    etc = binary.parent.parent / "etc"
    if not (etc / "init.d-posix" / "rcS").is_file():
        raise SitlError(f"no PX4 start-up script at {etc / 'init.d-posix' / 'rcS'}")
    return etc


def _lock_free(instance: int) -> bool:
    """No PX4 holds instance ``instance`` (PX4 locks ``/tmp/px4_lock-N`` while it runs)."""
    path = Path(f"/tmp/px4_lock-{instance}")
    if not path.exists():
        return True
    try:
        with open(path, "rb") as f:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            fcntl.flock(f, fcntl.LOCK_UN)
    except OSError:
        return False
    return True


def instance_free(i: int) -> bool:
    """No one holds instance ``i``'s lock or any of its UDP ports."""
    return _lock_free(i) and all(port_free(p + i, socket.SOCK_DGRAM) for p in _PORTS)


def _links(binary: Path, folder: Path) -> Path:
    """A ``bin/`` in ``folder`` with ``px4`` and every ``px4-<name>`` command beside
    ``binary`` as links to it (scripts, ``px4-alias.sh``, link to themselves)."""
    bin_dir = folder / "bin"
    bin_dir.mkdir(parents=True, exist_ok=True)
    for path in [binary, *binary.parent.glob("px4-*")]:
        link = bin_dir / path.name
        if not link.is_symlink():
            link.symlink_to(path if path.suffix == ".sh" else binary)
    return bin_dir


def _launch(binary: Path, etc: Path, instance: int, home: Home, folder: Path,
            speed_factor: float) -> Px4Instance:  # fmt: skip
    workdir = folder / "w"
    workdir.mkdir(parents=True, exist_ok=True)
    bin_dir = _links(binary, folder)
    env = {
        **os.environ,
        "PATH": f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}",
        "PX4_SIM_MODEL": "sihsim_quadx",
        "PX4_HOME_LAT": f"{home.lat_deg:.7f}",
        "PX4_HOME_LON": f"{home.lon_deg:.7f}",
        "PX4_HOME_ALT": f"{home.alt_amsl_m:g}",
    }
    if speed_factor != 1.0:
        env["PX4_SIM_SPEED_FACTOR"] = f"{speed_factor:g}"
    cmd = [str(bin_dir / "px4"), "-d", "-s", str(etc / "init.d-posix" / "rcS"),
           "-w", str(workdir), "-i", str(instance), str(etc)]  # fmt: skip
    return Px4Instance(instance, home, folder, spawn(cmd, folder, "PX4 SITL", env))


def _wait_started(proc: Px4Instance, timeout_s: float) -> bool:
    """Until PX4's start-up script is through (True), or it could not take its
    instance (False: another one took it meanwhile; stopped)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        text = proc.log_path.read_text(encoding="utf-8", errors="replace")
        # A link that could not bind does not stop the start-up script: look first.
        if "already running" in text or "bind failed" in text.lower():
            proc.stop()
            return False
        if _READY in text:
            return True
        proc.check_alive()
        time.sleep(0.05)
    proc.stop()
    raise SitlError(
        f"PX4 SITL instance {proc.instance} (pid {proc.pid}) did not start within "
        f"{timeout_s:.0f} s; the end of its output:\n{proc.output_tail()}"
    )


def start_px4(
    binary: Path, folder: Path, homes: Sequence[Home], *, speed_factor: float = 1.0
) -> list[Px4Instance]:
    """Start one PX4 SITL per home, on free instance numbers, each in
    ``folder / f"px4-{k}"``. Returns once each one's start-up script is through.
    On failure the ones started are stopped.

    Raises
    ------
    SitlError
        Missing binary, no free instance, or a process died at start (the message
        has the tail of its output).
    """
    etc = check_binary(binary)

    def launch(k: int, instance: int, home: Home) -> Px4Instance:
        return _launch(binary, etc, instance, home, folder / f"px4-{k}", speed_factor)

    return start_each(
        homes, launch, lambda p: _wait_started(p, _STARTED_S), instance_free, _MAX_INSTANCE
    )


@contextlib.contextmanager
def running(binary: Path, folder: Path, homes: Sequence[Home], **kwargs: Any
            ) -> Iterator[list[Px4Instance]]:  # fmt: skip
    """:func:`start_px4` for the block, :func:`stop_all` after."""
    instances = start_px4(binary, folder, homes, **kwargs)
    try:
        yield instances
    finally:
        stop_all(instances)
