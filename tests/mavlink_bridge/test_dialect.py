"""pymavlink connections: MAVLink 2, and nothing listening beyond loopback unless asked."""

import asyncio
import os
import socket
from pathlib import Path

import pytest

from lattice_sim.stub_vehicle.config import StubConfig
from lattice_sim.stub_vehicle.vehicle import StubVehicle
from mavlink_bridge.connect import BACKENDS, connect
from mavlink_bridge.dialect import keep_on_loopback, mavlink2_connection


def _own_inet_sockets() -> list[tuple[str, int]]:
    """``(local address, port)`` of this process's bound UDP sockets and listening
    TCP sockets, from Linux's ``/proc`` (IPv4)."""
    inodes = set()
    for fd in Path("/proc/self/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    found = []
    for table, listening in (("udp", None), ("tcp", "0A")):
        for line in Path(f"/proc/net/{table}").read_text().splitlines()[1:]:
            fields = line.split()
            if fields[9] not in inodes or (listening and fields[3] != listening):
                continue
            hex_ip, hex_port = fields[1].split(":")
            ip = socket.inet_ntoa(bytes.fromhex(hex_ip)[::-1])
            found.append((ip, int(hex_port, 16)))
    return found


@pytest.mark.parametrize("host", ["127.0.0.1", "localhost", "127.0.0.2"])
def test_a_udpout_to_loopback_is_bound_to_loopback(host, free_udp_port):
    conn = mavlink2_connection(f"udpout:{host}:{free_udp_port()}")
    try:
        assert conn.port.getsockname()[0] == "127.0.0.1"
        conn.mav.heartbeat_send(6, 8, 0, 0, 0)  # and it still sends
    finally:
        conn.close()


def test_a_udpout_to_another_machine_and_listening_urls_are_left_as_asked(free_udp_port):
    remote = mavlink2_connection("udpout:192.0.2.1:14550")  # TEST-NET: never sent to
    listening = mavlink2_connection(f"udpin:0.0.0.0:{free_udp_port()}")  # asked for
    try:
        assert remote.port.getsockname() == ("0.0.0.0", 0)  # the kernel's choice, later
        assert listening.port.getsockname()[0] == "0.0.0.0"
        keep_on_loopback(listening)  # a no-op on a listening socket
        assert listening.port.getsockname()[0] == "0.0.0.0"
    finally:
        remote.close()
        listening.close()


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_stub_and_a_connected_vehicle_listen_on_loopback_only(backend, free_udp_port):
    """The stub's default endpoint (udpout to 127.0.0.1) and the bridge's udpin with
    no host: every socket this process holds is bound to loopback."""
    port = free_udp_port()
    before = set(_own_inet_sockets())
    stub = StubVehicle(StubConfig(connect=(f"udpout:127.0.0.1:{port}",), speedup=20.0)).start()

    async def main() -> list[tuple[str, int]]:
        async with connect(f"udpin://:{port}", backend=backend, timeout_s=10) as v:
            await v.wait_ready(10)
            return _own_inet_sockets()

    try:
        sockets = asyncio.run(main())
    finally:
        stub.stop()
    ours = [s for s in sockets if s not in before]
    assert ("127.0.0.1", port) in ours, ours  # the bridge's udpin
    assert len(ours) >= 2, ours  # and the stub's socket
    assert all(ip.startswith("127.") for ip, _ in ours), ours
