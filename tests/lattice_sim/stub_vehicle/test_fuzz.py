"""Fuzzing the stub vehicle: random and mutated MAVLink packets over its real UDP link.

Whatever arrives (messages with any field values, packets with flipped bytes, noise),
the stub never raises and still answers a command afterwards. Bounded for CI; a longer
run: ``UAVSENSE_FUZZ_EXAMPLES=5000 pytest tests/lattice_sim/stub_vehicle/test_fuzz.py``.
"""

import socket

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lattice_sim.stub_vehicle.config import StubConfig
from lattice_sim.stub_vehicle.dispatch import MISSION_MESSAGES
from lattice_sim.stub_vehicle.vehicle import StubVehicle
from mavlink_bridge.dialect import mav
from tests.fuzzing import EXAMPLES, damaged, messages

HANDLED = [
    "COMMAND_LONG", "COMMAND_INT", "SET_POSITION_TARGET_LOCAL_NED",
    "SET_POSITION_TARGET_GLOBAL_INT", "SET_MODE", "MISSION_SET_CURRENT", "PARAM_REQUEST_LIST",
    "PARAM_REQUEST_READ", "PARAM_SET", "HEARTBEAT", "TIMESYNC", "REQUEST_DATA_STREAM",
    "FENCE_POINT", "FENCE_FETCH_POINT", *MISSION_MESSAGES,
]  # fmt: skip
KNOWN_COMMANDS = sorted(mav.enums["MAV_CMD"])
GCS = mav.MAVLink(None, srcSystem=255, srcComponent=190)


def _addressed(msg):
    """Mostly to this vehicle (system 1, its autopilot), as a ground station sends."""
    for field, value in (("target_system", 1), ("target_component", 1)):
        if hasattr(msg, field):
            setattr(msg, field, value)
    return msg


@st.composite
def packets(draw):
    """One packet: a message of a type the stub handles (commands among the known
    ones, mostly), the same with bytes flipped, or noise."""
    msg = draw(messages(HANDLED))
    if draw(st.booleans()):
        msg = _addressed(msg)
    if msg.get_type() in ("COMMAND_LONG", "COMMAND_INT") and draw(st.booleans()):
        msg.command = draw(st.sampled_from(KNOWN_COMMANDS))
    return damaged(draw, msg.pack(GCS))


class Station:
    """A UDP socket the stub sends to, that sends packets back to the stub's socket."""

    def __init__(self, stub_config) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        port = self.sock.getsockname()[1]
        self.stub = StubVehicle(stub_config(connect=(f"udpout:127.0.0.1:{port}",)))
        self.stub_addr = self.stub.link.connections[0].port.getsockname()
        self.parser = mav.MAVLink(None)

    def send(self, data: bytes) -> None:
        self.sock.sendto(data, self.stub_addr)

    def drain(self) -> list:
        got = []
        while True:
            try:
                data = self.sock.recv(65536)
            except BlockingIOError:
                return got
            got += self.parser.parse_buffer(data) or []

    def close(self) -> None:
        self.stub.link.close()
        self.sock.close()


@pytest.fixture(
    scope="module",
    params=[
        dict(flavour="px4"),
        dict(flavour="ardupilot"),
        dict(flavour="ardupilot", firmware="legacy"),
    ],
    ids=["px4", "ardupilot", "ardupilot-legacy"],
)
def station(request):
    s = Station(lambda **kw: StubConfig(speedup=20.0, **request.param, **kw))
    yield s
    s.close()


@settings(max_examples=EXAMPLES, deadline=None)
@given(batch=st.lists(packets(), min_size=1, max_size=8))
def test_any_packets_leave_the_stub_running_and_answering(station, batch):
    for data in batch:
        station.send(data)
    station.stub._tick(0.05)  # receive, handle, fly, stream: must not raise
    station.drain()
    ping = mav.MAVLink_command_long_message(
        1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0
    )
    # A broken frame may swallow the next packets' bytes (MAVLink parsers read a byte
    # stream): as a client does, ask again. A frame is at most 280 bytes, the ping 41:
    # after 7 pings the parser is in step again, 12 leave room for the resync.
    acks = []
    for _ in range(12):
        station.send(ping.pack(GCS))
        station.stub._tick(0.05)
        acks = [m for m in station.drain() if m.get_type() == "COMMAND_ACK"]
        if any(a.command == mav.MAV_CMD_REQUEST_MESSAGE for a in acks):
            break
    assert any(a.command == mav.MAV_CMD_REQUEST_MESSAGE for a in acks), acks
