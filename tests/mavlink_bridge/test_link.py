"""The link itself: ports that cannot open, a TCP peer that leaves, both directions in
the tlog."""

import asyncio
import socket
import threading

import pytest

from mavlink_bridge.dialect import mav, mavlink2_connection
from mavlink_bridge.errors import LinkOpenError
from mavlink_bridge.link import Link


def test_a_port_that_cannot_open_names_the_url_and_what_to_check():
    with socket.create_server(("127.0.0.1", 0)) as s:
        port = s.getsockname()[1]
    url = f"tcp:127.0.0.1:{port}"  # nobody listens there now: refused

    async def main():
        await Link(url).open()

    with pytest.raises(LinkOpenError) as info:
        asyncio.run(main())
    err = info.value
    assert err.url == url and isinstance(err.error, OSError)
    assert str(err).startswith(f"{url}: cannot open the port: ")
    assert "is SITL running?" in err.hint and err.hint in str(err)


def test_a_tcp_peer_that_closes_is_noticed_and_both_directions_are_logged(tmp_path):
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    vehicle = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    heartbeat = vehicle.heartbeat_encode(2, 12, 0, 0, 3).pack(vehicle)

    def serve():
        conn, _ = server.accept()
        conn.sendall(heartbeat)
        conn.recv(1024)  # our heartbeat
        conn.close()

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    tlog = tmp_path / "tcp.tlog"

    async def main():
        link = Link(f"tcp:127.0.0.1:{port}", tlog=tlog)
        heard = []
        link.on_message(heard.append)
        await link.open()
        link.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        for _ in range(200):
            if link.peer_closed:
                break
            await asyncio.sleep(0.01)
        link.close()
        return heard, link.peer_closed

    try:
        heard, closed = asyncio.run(main())
    finally:
        server.close()
        thread.join(5)
    assert closed
    assert [(m.get_type(), m.get_srcSystem()) for m in heard] == [("HEARTBEAT", 1)]
    log = mavlink2_connection(str(tlog))
    logged = []
    while (msg := log.recv_match()) is not None:
        logged.append((msg.get_type(), msg.get_srcSystem(), msg.type))
    log.close()
    assert sorted(logged) == [("HEARTBEAT", 1, 2), ("HEARTBEAT", 255, mav.MAV_TYPE_GCS)]


def test_a_signing_link_passes_on_only_packets_signed_with_its_key(free_udp_port):
    from mavlink_bridge import signing

    key = bytes(range(32))
    port = free_udp_port()
    good = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    signing.enable(good, key)
    forged = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    signing.enable(forged, bytes(32))
    plain = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    packets = [
        plain.heartbeat_encode(2, 12, 0, 1, 3).pack(plain),  # unsigned
        forged.heartbeat_encode(2, 12, 0, 2, 3).pack(forged),  # another key
        good.heartbeat_encode(2, 12, 0, 3, 3).pack(good),
        plain.radio_status_encode(200, 190, 100, 0, 0, 0, 0).pack(plain),  # radios: unsigned
    ]
    packets.append(packets[2])  # a replay of the good one

    async def main():
        link = Link(f"udpin:127.0.0.1:{port}", signing_key=key)
        heard, raw = [], []
        link.on_message(heard.append)
        link.on_bytes(raw.append)
        await link.open()
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for p in packets:
            sender.sendto(p, ("127.0.0.1", port))
        await asyncio.sleep(0.3)
        sender.close()
        link.close()
        return heard, raw, link.rejected

    heard, raw, rejected = asyncio.run(main())
    assert [(m.get_type(), getattr(m, "custom_mode", None)) for m in heard] == [
        ("HEARTBEAT", 3), ("RADIO_STATUS", None)
    ]  # fmt: skip
    assert raw == [bytes(packets[2]), bytes(packets[3])]  # MAVSDK sees no more than we do
    assert rejected == 3
