"""Fixtures of the mission tests."""

import pytest

from lattice_sim.stub_vehicle.config import StubConfig
from lattice_sim.stub_vehicle.vehicle import StubVehicle


@pytest.fixture
def with_stub(free_udp_port):
    """``with_stub(**config)``: a started stub on a fresh port and its URL (the test
    stops it)."""

    taken: set[int] = set()

    def start(**config):
        # A port handed out is free again until the bridge binds it: another stub of
        # the same test could be given it too (seen once: "lists one URL twice").
        port = free_udp_port()
        while port in taken:
            port = free_udp_port()
        taken.add(port)
        stub = StubVehicle(StubConfig(connect=(f"udpout:127.0.0.1:{port}",), **config)).start()
        return stub, f"udpin://127.0.0.1:{port}"

    return start
