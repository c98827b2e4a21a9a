"""What the ArduCopter and PX4 process managers share: homes, free ports, and
starting and stopping a simulator process by its own PID."""

from __future__ import annotations

import ctypes
import math
import signal
import socket
import subprocess
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, TypeVar

__all__ = [
    "Home",
    "SimProcess",
    "SitlError",
    "homes_around",
    "output_tail",
    "port_free",
    "spawn",
    "start_each",
    "stop_all",
    "terminate",
]


class SitlError(RuntimeError):
    """A simulator binary that is missing, or a process that died or did not start."""


@dataclass(frozen=True)
class Home:
    """Where a simulated vehicle starts."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    heading_deg: float = 0.0

    def arg(self) -> str:
        """ArduPilot SITL's ``--home LAT,LON,ALT_AMSL,HEADING``."""
        return f"{self.lat_deg:.7f},{self.lon_deg:.7f},{self.alt_amsl_m:g},{self.heading_deg:g}"


def homes_around(anchor: Home, n: int, spacing_m: float = 4.0) -> list[Home]:
    """``n`` homes in a row eastwards from ``anchor``, ``spacing_m`` apart (small
    distances: a flat-earth offset is exact to millimetres)."""
    r_earth = 6378137.0
    dlon = math.degrees(spacing_m / (r_earth * math.cos(math.radians(anchor.lat_deg))))
    return [
        Home(anchor.lat_deg, anchor.lon_deg + i * dlon, anchor.alt_amsl_m, anchor.heading_deg)
        for i in range(n)
    ]


def port_free(port: int, kind: int) -> bool:
    """Nobody holds ``port`` (connections in TIME_WAIT do not count: the simulators
    reuse the address as we do here)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return False
    return True


_LIBC = ctypes.CDLL(None, use_errno=True) if sys.platform == "linux" else None


def _die_with_parent() -> None:  # runs in the child, between fork and exec
    """Linux: the simulator gets SIGTERM if the test process dies without stopping it."""
    if _LIBC is not None:
        _LIBC.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


def spawn(
    cmd: Sequence[str], folder: Path, what: str, env: Mapping[str, str] | None = None
) -> subprocess.Popen[bytes]:
    """Start ``cmd`` directly (no shell: the PID is the simulator's own) in ``folder``,
    its output into ``folder / "sitl.log"``, in a session of its own (a Ctrl-C meant
    for pytest or fly is not for it)."""
    with open(folder / "sitl.log", "wb") as log:
        try:
            return subprocess.Popen(
                list(cmd),
                cwd=folder,
                env=None if env is None else dict(env),
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
                preexec_fn=_die_with_parent if _LIBC is not None else None,
            )
        except OSError as exc:
            raise SitlError(f"cannot start the {what} {cmd[0]}: {exc}") from None


def terminate(process: subprocess.Popen[bytes], timeout_s: float = 10.0) -> int:
    """SIGTERM to ``process``, SIGKILL if it is still there after ``timeout_s``;
    returns its exit code."""
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout_s)
    code = process.returncode
    assert code is not None
    return code


def output_tail(log: Path, lines: int = 25) -> str:
    """The last ``lines`` of a simulator's output file."""
    try:
        text = log.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return "(no output)"
    return "\n".join(text.splitlines()[-lines:]) or "(no output)"


class SimProcess:
    """What a running simulator process offers whatever the autopilot: a subclass
    has ``instance``, ``folder`` (its output in ``folder / "sitl.log"``) and
    ``process``, and names itself in :attr:`what`."""

    what: ClassVar[str] = "simulator"
    instance: int
    folder: Path
    process: subprocess.Popen[bytes]

    @property
    def pid(self) -> int:
        return self.process.pid

    @property
    def log_path(self) -> Path:
        return self.folder / "sitl.log"

    def output_tail(self, lines: int = 25) -> str:
        return output_tail(self.log_path, lines)

    def alive(self) -> bool:
        return self.process.poll() is None

    def check_alive(self) -> None:
        """Raise :class:`SitlError` (with the tail of its output) if it exited."""
        code = self.process.poll()
        if code is not None:
            raise SitlError(
                f"{self.what} instance {self.instance} (pid {self.pid}) exited with code "
                f"{code}; the end of its output ({self.log_path}):\n{self.output_tail()}"
            )

    def stop(self, timeout_s: float = 10.0) -> int:
        """SIGTERM to this process (its own PID), SIGKILL if it is still there after
        ``timeout_s``; returns its exit code."""
        return terminate(self.process, timeout_s)


def stop_all(instances: Sequence[SimProcess], timeout_s: float = 10.0) -> None:
    """Stop each instance (SIGTERM to all first, so they stop in parallel)."""
    for proc in instances:
        if proc.process.poll() is None:
            proc.process.send_signal(signal.SIGTERM)
    for proc in instances:
        proc.stop(timeout_s)


P = TypeVar("P", bound=SimProcess)


def start_each(
    homes: Sequence[Home],
    launch: Callable[[int, int, Home], P],
    took: Callable[[P], bool],
    free: Callable[[int], bool],
    max_instance: int,
) -> list[P]:
    """One process per home, on the first free instance numbers: ``launch(k,
    instance, home)`` starts the ``k``-th, ``took(proc)`` waits until it runs (False:
    another program took its instance after ``free`` said it was free; ``proc`` is
    stopped and the next number is tried). On failure the ones started are stopped.

    Raises
    ------
    SitlError
        No free instance number below ``max_instance``.
    """
    started: list[P] = []
    candidates = iter(range(max_instance))
    try:
        for k, home in enumerate(homes):
            while True:
                instance = next((i for i in candidates if free(i)), None)
                if instance is None:
                    raise SitlError(f"no free instance number below {max_instance}")
                proc = launch(k, instance, home)
                started.append(proc)
                if took(proc):
                    break
                started.remove(proc)
    except BaseException:
        stop_all(started)
        raise
    return started
