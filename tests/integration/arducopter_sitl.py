"""ArduCopter SITL processes for the integration suite: started, found, stopped.

:func:`start_sitl` starts ``n`` ArduCopter SITL processes, each in a scratch folder of
its own (SITL writes ``eeprom.bin`` and ``logs/`` where it starts), on the first free
instance numbers (instance ``i`` listens on TCP ``5760 + 10 i`` for SERIAL0 and, once
booted, ``5762 + 10 i`` / ``5763 + 10 i`` for SERIAL1 / SERIAL2), each with its own home
and ``SYSID_THISMAV`` (written to an extra ``.parm`` file in its folder, passed after
the defaults). Each process is started directly (no shell), so the PID held is the
SITL's own; :meth:`SitlInstance.stop` sends it SIGTERM, then SIGKILL after a timeout.

SITL boots only when a first client connects to SERIAL0, and it serves one client per
port; a client may reconnect after another one closed. Unless told otherwise (a test
of a vehicle that boots when its first client comes), it is started with SERIAL0 not
waiting (``--uartA tcp:0``): a SERIAL0 client that leaves during the boot otherwise
stalls it until the next one, a race that left vehicles silent. The SERIAL1/SERIAL2 ports
exist only after the boot, so a monitor connects once the flight (or :meth:`boot`)
did.
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import time
from collections.abc import Callable, Iterator, Sequence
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

__all__ = [
    "Home",
    "SitlError",
    "SitlInstance",
    "check_binary",
    "homes_around",
    "instance_free",
    "listening",
    "running",
    "start_sitl",
    "stop_all",
]

_BASE_TCP = 5760  # SERIAL0; SERIAL1 and SERIAL2 are +2 and +3
_RC_IN_UDP = 5501  # SITL's RC input, +10 per instance too
_MAX_INSTANCE = 60
_LISTENING_S = 15.0  # from start to "Waiting for connection"


def listening(port: int) -> bool:
    """Something listens on TCP ``port`` — found without connecting to it (a
    connection would be SITL's one client there)."""
    tables = [Path("/proc/net/tcp"), Path("/proc/net/tcp6")]
    if not tables[0].exists():
        return not port_free(port, socket.SOCK_STREAM)
    for table in tables:
        with contextlib.suppress(OSError):
            for line in table.read_text().splitlines()[1:]:
                fields = line.split()
                if fields[3] == "0A" and int(fields[1].rsplit(":", 1)[1], 16) == port:
                    return True
    return False


def instance_free(i: int) -> bool:
    """No one holds instance ``i``'s TCP ports (SERIAL0..2) nor its RC-input UDP port."""
    tcp = [_BASE_TCP + 10 * i + k for k in (0, 2, 3)]
    return all(port_free(p, socket.SOCK_STREAM) for p in tcp) and port_free(
        _RC_IN_UDP + 10 * i, socket.SOCK_DGRAM
    )


@dataclass
class SitlInstance(SimProcess):
    """One running ArduCopter SITL process.

    Attributes
    ----------
    instance : int
        SITL's ``-I``: its ports are ``5760 + 10 instance`` (SERIAL0), +2, +3.
    system_id : int
        Its ``SYSID_THISMAV``.
    home : Home
    folder : Path
        Its scratch folder (working directory, ``sitl.log`` with its output).
    process : subprocess.Popen
    """

    instance: int
    system_id: int
    home: Home
    folder: Path
    process: subprocess.Popen[bytes]
    speedup: float
    what: ClassVar[str] = "ArduCopter SITL"

    @property
    def port(self) -> int:
        """SERIAL0's TCP port (the flight's)."""
        return _BASE_TCP + 10 * self.instance

    @property
    def url(self) -> str:
        """The URL ``uavsense`` connects to (SERIAL0)."""
        return f"tcp:127.0.0.1:{self.port}"

    def serial_port(self, serial: int) -> int:
        """TCP port of SERIAL1 (``5762 + 10 i``) or SERIAL2 (``5763 + 10 i``)."""
        if serial not in (1, 2):
            raise ValueError(f"SERIAL{serial}: only SERIAL1 and SERIAL2 are further TCP ports")
        return self.port + 1 + serial

    def onboard_logs(self) -> list[Path]:
        """The DataFlash logs the vehicle wrote so far (one per arming), oldest first."""
        return sorted((self.folder / "logs").glob("*.BIN"))

    def boot(self, timeout_s: float = 20.0) -> None:
        """Boot the SITL: connect to SERIAL0 and stay until it speaks MAVLink there
        (its start-up blocks until a SERIAL0 client is connected: a client that
        leaves too early leaves it waiting for the next one) and SERIAL1 listens."""
        deadline = time.monotonic() + timeout_s
        with socket.create_connection(("127.0.0.1", self.port), timeout=timeout_s) as s:
            while True:
                s.settimeout(max(deadline - time.monotonic(), 0.1))
                try:
                    data: bytes | None = s.recv(512)
                except TimeoutError:
                    data = None
                if data:
                    break
                self.check_alive()
                if data == b"" or time.monotonic() > deadline:
                    raise SitlError(
                        f"ArduCopter SITL instance {self.instance}: no MAVLink on TCP "
                        f"{self.port} (closed, or {timeout_s:.0f} s passed); the end of its "
                        f"output:\n{self.output_tail()}"
                    )
            self.wait_port(self.serial_port(1), max(deadline - time.monotonic(), 0.1))
            self._wait_output(f"on TCP port {self.serial_port(1)}", deadline)

    def _until(self, done: Callable[[], bool], deadline: float, failed: str) -> None:
        """Poll ``done`` until it holds; after ``deadline``, raise :class:`SitlError`
        saying ``failed`` and the end of the SITL's output."""
        while not done():
            self.check_alive()
            if time.monotonic() > deadline:
                raise SitlError(
                    f"ArduCopter SITL instance {self.instance}: {failed}; the end of its "
                    f"output:\n{self.output_tail()}"
                )
            time.sleep(0.05)

    def _wait_output(self, text: str, deadline: float) -> None:
        """Until the SITL's output says ``text`` (a port someone else listens on looks
        listening too: only its own output says it is the SITL's)."""
        self._until(
            lambda: text in self.log_path.read_text(encoding="utf-8", errors="replace"),
            deadline, f"its output never said {text!r}",
        )  # fmt: skip

    def wait_port(self, port: int, timeout_s: float) -> None:
        """Until something listens on TCP ``port`` (found without connecting: a
        connection would be SITL's one client on that port)."""
        self._until(lambda: listening(port), time.monotonic() + timeout_s,
                    f"nothing listens on TCP {port} after {timeout_s:.0f} s")  # fmt: skip


def _parm_file(folder: Path, system_id: int) -> Path:
    """The instance's own defaults, loaded after the given ones: its system id, and
    MAVLink 2 on SERIAL1/SERIAL2 (SITL's default there is MAVLink 1, on which
    ArduPilot refuses mission-protocol transfers such as a fence download)."""
    path = folder / "instance.parm"
    lines = [f"SYSID_THISMAV {system_id}", "SERIAL1_PROTOCOL 2", "SERIAL2_PROTOCOL 2"]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _wait_listening(proc: SitlInstance, timeout_s: float) -> str | None:
    """Until the SITL listens on SERIAL0 (None: waiting there for its first client, or
    running without waiting), or it failed to bind its port (the output's tail) —
    another program took the port meanwhile."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        text = proc.log_path.read_text(encoding="utf-8", errors="replace")
        if "bind failed" in text:
            proc.stop()
            return proc.output_tail()
        proc.check_alive()
        own = "Waiting for connection" in text or f"Serial port 0 on TCP port {proc.port}" in text
        if own and listening(proc.port):
            return None
        time.sleep(0.05)
    proc.stop()
    raise SitlError(
        f"ArduCopter SITL instance {proc.instance} (pid {proc.pid}) did not listen on TCP "
        f"{proc.port} within {timeout_s:.0f} s; the end of its output:\n{proc.output_tail()}"
    )


def _launch(
    binary: Path, defaults: Sequence[Path], instance: int, system_id: int, home: Home,
    speedup: float, folder: Path, model: str, wait_for_client: bool,
) -> SitlInstance:  # fmt: skip
    folder.mkdir(parents=True, exist_ok=True)
    parms = [*defaults, _parm_file(folder, system_id)]
    cmd = [
        str(binary), "-S", f"-I{instance}", "-w", "--home", home.arg(), "--model", model,
        "--speedup", f"{speedup:g}", "--defaults", ",".join(str(p) for p in parms),
    ]  # fmt: skip
    if not wait_for_client:
        cmd += ["--uartA", "tcp:0"]
    process = spawn(cmd, folder, "ArduCopter SITL")
    return SitlInstance(instance, system_id, home, folder, process, speedup)


def check_binary(binary: Path, defaults: Sequence[Path]) -> None:
    """Raise :class:`SitlError` unless ``binary`` is an executable file and every
    defaults file exists."""
    if not binary.is_file():
        raise SitlError(f"no ArduCopter SITL binary at {binary}")
    if not os.access(binary, os.X_OK):
        raise SitlError(f"the ArduCopter SITL binary {binary} is not executable")
    for parm in defaults:
        if not parm.is_file():
            raise SitlError(f"no SITL defaults file at {parm}")


def start_sitl(
    binary: Path,
    defaults: Path | Sequence[Path],
    folder: Path,
    homes: Sequence[Home],
    *,
    speedup: float = 5.0,
    first_system_id: int = 1,
    model: str = "+",
    wait_for_client: bool = True,
) -> list[SitlInstance]:
    """Start one SITL per home, on free instance numbers, system ids
    ``first_system_id``, +1, …; each in ``folder / f"sitl{k}"``. Returns once each
    listens on SERIAL0 (waiting there for its first client to boot, if
    ``wait_for_client``). On failure the ones started are stopped.

    Raises
    ------
    SitlError
        Missing binary or defaults, no free instance, or a process died at start
        (the message has the tail of its output).
    """
    parms = [Path(defaults)] if isinstance(defaults, (str, Path)) else [Path(p) for p in defaults]
    check_binary(binary, parms)

    def launch(k: int, instance: int, home: Home) -> SitlInstance:
        return _launch(
            binary, parms, instance, first_system_id + k, home, speedup, folder / f"sitl{k}",
            model, wait_for_client,
        )  # fmt: skip

    # None: it listens; else its port was taken after our check (stopped).
    return start_each(
        homes, launch, lambda p: _wait_listening(p, _LISTENING_S) is None, instance_free,
        _MAX_INSTANCE,
    )  # fmt: skip


@contextlib.contextmanager
def running(
    binary: Path,
    defaults: Path | Sequence[Path],
    folder: Path,
    homes: Sequence[Home],
    **kwargs: Any,
) -> Iterator[list[SitlInstance]]:
    """:func:`start_sitl` for the block, :func:`stop_all` after."""
    instances = start_sitl(binary, defaults, folder, homes, **kwargs)
    try:
        yield instances
    finally:
        stop_all(instances)
