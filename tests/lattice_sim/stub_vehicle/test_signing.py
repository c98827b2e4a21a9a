"""MAVLink 2 signing on the stub: nobody without the key commands it, not even by
replaying a packet of someone who has it."""

import time

import pytest

from lattice_sim.stub_vehicle.config import StubConfig
from lattice_sim.stub_vehicle.vehicle import StubVehicle
from mavlink_bridge import signing
from mavlink_bridge.dialect import mav, mavlink2_connection

KEY = bytes(range(32))
ARM = mav.MAV_CMD_COMPONENT_ARM_DISARM


@pytest.fixture
def signed_stub(free_udp_port):
    """``(stub, port)``: a signed PX4 stub sending to ``port``; stopped afterwards."""
    port = free_udp_port()
    stub = StubVehicle(
        StubConfig(speedup=5.0, connect=(f"udpout:127.0.0.1:{port}",), signing_key=KEY)
    ).start()
    yield stub, port
    stub.stop()


def ground(port, key=None):
    conn = mavlink2_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    if key is not None:
        signing.enable(conn.mav, key)
    assert conn.recv_match(type="HEARTBEAT", blocking=True, timeout=5) is not None
    return conn


def texts(conn, seconds):
    got, deadline = [], time.monotonic() + seconds
    while time.monotonic() < deadline:
        msg = conn.recv_match(type="STATUSTEXT", blocking=True, timeout=0.1)
        if msg is not None:
            got.append(msg.text)
    return got


def arm_packet(conn, arm: int = 1) -> bytes:
    msg = conn.mav.command_long_encode(1, 1, ARM, 0, arm, 0, 0, 0, 0, 0, 0)
    packet = msg.pack(conn.mav)
    conn.mav.seq = (conn.mav.seq + 1) % 256
    return bytes(packet)


def until(predicate, seconds=3.0):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def test_the_stub_signs_what_it_sends(signed_stub):
    _, port = signed_stub
    conn = ground(port)  # an unsigned parser still reads signed packets
    for _ in range(5):
        packet = conn.recv_match(blocking=True, timeout=5).get_msgbuf()
        assert packet[2] & mav.MAVLINK_IFLAG_SIGNED and len(packet) > 12 + 13
    conn.close()


def test_an_unsigned_client_cannot_arm_it_and_is_told_why(signed_stub):
    stub, port = signed_stub
    conn = ground(port)
    for _ in range(3):
        conn.write(arm_packet(conn))
        time.sleep(0.2)
    said = texts(conn, 1.5)
    assert not stub.armed
    assert any(t.startswith("Rejected unsigned COMMAND_LONG") for t in said), said
    conn.close()


def test_a_wrong_key_is_refused_and_the_right_one_arms(signed_stub):
    stub, port = signed_stub
    wrong = ground(port)  # reads the stub; signs with a key of its own
    forger = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    signing.enable(forger, bytes(32))
    wrong.write(forger.command_long_encode(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0).pack(forger))
    said = texts(wrong, 1.5)
    assert not stub.armed
    assert any("bad signature or replay, COMMAND_LONG" in t for t in said), said
    wrong.close()
    right = ground(port, key=KEY)
    right.write(arm_packet(right))
    assert until(lambda: stub.armed)
    right.close()


def test_a_replayed_signed_packet_is_refused(signed_stub):
    stub, port = signed_stub
    conn = ground(port, key=KEY)
    arm = arm_packet(conn)
    conn.write(arm)
    assert until(lambda: stub.armed)
    conn.write(arm_packet(conn, arm=0))
    assert until(lambda: not stub.armed)
    conn.write(arm)  # recorded off the air and sent again: its timestamp is old
    said = texts(conn, 1.5)
    assert not stub.armed
    assert any("bad signature or replay" in t for t in said), said
    conn.close()


def test_a_key_must_be_32_bytes_and_is_never_shown():
    with pytest.raises(ValueError, match="32 bytes"):
        StubConfig(signing_key=b"short")
    assert KEY.hex() not in repr(StubConfig(signing_key=KEY))
    assert repr(KEY) not in repr(StubConfig(signing_key=KEY))
