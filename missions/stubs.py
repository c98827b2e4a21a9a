"""Stub vehicles for ``uavsense fly``: one ``uavsense stub`` process per UAV.

Each stub runs in a process of its own, like SITL, so that it does not share our
interpreter, in a session of its own so that the terminal's Ctrl-C reaches ``fly``
(which sends the RTL) and not the vehicles. It stands on the field below its UAV's
start pose and sends to a free loopback UDP port.
"""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from missions.config import MissionError
from missions.sections import VehicleSection

__all__ = ["StubProcess", "free_udp_port", "start_stub"]

_STOP_WAIT_S = 5.0


def free_udp_port() -> int:
    """A loopback UDP port nobody holds right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class StubProcess:
    """A running stub vehicle: its process, its log file and the URL to fly it on."""

    process: subprocess.Popen[bytes]
    log: IO[str]
    url: str
    interrupted: bool = False

    def interrupt(self) -> None:
        """Ask it to stop (SIGINT, as Ctrl-C), once, without waiting: a second SIGINT
        would cut its own shutdown short (as a second Ctrl-C does)."""
        if self.process.poll() is None and not self.interrupted:
            self.process.send_signal(signal.SIGINT)
            self.interrupted = True

    def stop(self) -> None:
        """Ask it to stop, kill it if it does not within a few seconds, close its log."""
        self.interrupt()
        try:
            self.process.wait(_STOP_WAIT_S)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        self.log.close()


def start_stub(
    uav: int,
    home: tuple[float, float, float],
    vehicle: VehicleSection,
    log_path: Path,
    seed: int = 0,
) -> StubProcess:
    """Start the stub of UAV ``uav`` with its home at ``home`` (lat_deg, lon_deg,
    alt_amsl_m) and the stub settings of ``vehicle``; its output goes to ``log_path``.
    Its packet losses and GPS noise are drawn from ``seed`` (the mission's).

    Raises
    ------
    MissionError
        ``vehicle.stub_firmware`` legacy with a flavour other than ArduPilot (said here,
        not by a stub process that would exit before its first heartbeat).
    """
    if vehicle.stub_firmware == "legacy" and vehicle.stub_flavour != "ardupilot":
        raise MissionError(
            "vehicle.stub_firmware = 'legacy' is ArduCopter 3.5: it needs "
            f"vehicle.stub_flavour = 'ardupilot', not {vehicle.stub_flavour!r}"
        )
    lat, lon, alt = home
    port = free_udp_port()
    v = vehicle
    cmd = [
        sys.executable, "-m", "missions.cli", "stub",
        "--first-instance", str(uav),
        "--flavour", v.stub_flavour,
        "--firmware", v.stub_firmware,
        "--speedup", repr(v.speedup),
        "--connect", f"udpout:127.0.0.1:{port}",
        # On the wire home is in 1e-7 degrees and millimetres: stand exactly there.
        "--home-lat-deg", repr(round(lat, 7)),
        "--home-lon-deg", repr(round(lon, 7)),
        "--home-alt-amsl-m", repr(round(alt, 3)),
        "--gps-noise-m", repr(v.stub_gps_noise_m),
        "--wind-north-m-s", repr(v.stub_wind_north_m_s),
        "--wind-east-m-s", repr(v.stub_wind_east_m_s),
        "--battery-endurance-s", repr(v.stub_battery_endurance_s),
        "--loss", repr(v.stub_link_loss),
        "--latency-s", repr(v.stub_link_latency_s),
        "--fault-seed", str(seed),
    ]  # fmt: skip
    if v.signing_key_file:  # the path only: the key never goes on a command line
        cmd += ["--signing-key-file", str(Path(v.signing_key_file).expanduser().resolve())]
    log = open(log_path, "w", encoding="utf-8")
    try:
        process = subprocess.Popen(
            cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
        )
    except OSError:
        log.close()
        raise
    return StubProcess(process, log, f"udpin://127.0.0.1:{port}")
