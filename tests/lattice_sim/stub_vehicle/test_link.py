"""The fault-injecting link over real loopback UDP: loss, latency, cuts, seeded draws."""

import time

import numpy as np
import pytest

from lattice_sim.stub_vehicle.link import Faults, FaultyLink
from mavlink_bridge.dialect import mav, mavlink2_connection


def beat(i: int):
    return mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, 12, 0, i, 0, 3)


@pytest.fixture
def pair(free_udp_port):
    """``pair(**faults)``: ``(link, ground)``, the stub's link sending to a pymavlink
    ground station on loopback; both closed afterwards."""
    opened = []

    def make(**faults):
        port = free_udp_port()
        ground = mavlink2_connection(f"udpin:127.0.0.1:{port}", source_system=255)
        link = FaultyLink((f"udpout:127.0.0.1:{port}",), 1, Faults(**faults))
        opened.extend([ground, link])
        return link, ground

    yield make
    for thing in opened:
        thing.close()


def received(ground, seconds: float = 0.3) -> list[int]:
    got, deadline = [], time.monotonic() + seconds
    while time.monotonic() < deadline:
        msg = ground.recv_match(type="HEARTBEAT", blocking=True, timeout=0.05)
        if msg is not None:
            got.append(msg.custom_mode)
    return got


def test_without_faults_everything_arrives_from_system_1_component_1(pair):
    link, ground = pair()
    for i in range(20):
        link.send(beat(i))
    msg = ground.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0)
    assert (msg.get_srcSystem(), msg.get_srcComponent(), msg.custom_mode) == (1, 1, 0)
    assert received(ground) == list(range(1, 20))


def test_loss_is_drawn_from_the_seed(pair):
    patterns = []
    for _ in range(2):
        link, ground = pair(loss_out=0.5, seed=7)
        for i in range(40):
            link.send(beat(i))
        patterns.append(received(ground))
    assert patterns[0] == patterns[1] and 5 < len(patterns[0]) < 35
    link, ground = pair(loss_out=1.0)
    link.send(beat(0))
    assert received(ground) == []


def test_latency_holds_packets_until_a_flush_when_due(pair):
    link, ground = pair(latency_s=0.2)
    link.send(beat(1))
    link.flush()
    assert received(ground, 0.1) == []
    time.sleep(0.15)
    link.flush()
    assert received(ground, 0.2) == [1]


def test_a_cut_drops_both_ways_and_what_was_delayed(pair):
    link, ground = pair(latency_s=0.05)
    link.send(beat(0))
    time.sleep(0.06)
    link.flush()
    assert received(ground) == [0]  # the ground station now knows where to answer
    ground.mav.heartbeat_send(mav.MAV_TYPE_GCS, 8, 0, 0, 0)
    time.sleep(0.02)
    assert list(link.incoming()) == []  # arrived, and delayed like everything
    time.sleep(0.06)
    assert [m.get_type() for m in link.incoming()] == ["HEARTBEAT"]
    ground.mav.heartbeat_send(mav.MAV_TYPE_GCS, 8, 0, 0, 0)
    time.sleep(0.02)
    assert list(link.incoming()) == []  # on its way in when the link is cut
    link.send(beat(1))  # delayed, then caught by the cut
    link.cut(1.0)
    assert link.is_cut()
    time.sleep(0.06)
    link.flush()
    link.send(beat(2))
    ground.mav.heartbeat_send(mav.MAV_TYPE_GCS, 8, 0, 0, 0)
    time.sleep(0.05)
    assert list(link.incoming()) == [] and received(ground, 0.1) == []
    while link.is_cut():
        time.sleep(0.02)
    link.send(beat(3))
    time.sleep(0.06)
    link.flush()
    assert received(ground) == [3]


def test_gps_noise_comes_from_the_seed_whatever_the_losses(pair):
    link, _ = pair(loss_in=0.5, loss_out=0.5, seed=3)
    rng = np.random.default_rng(3)
    assert link.gps_noise_m(0.5) == pytest.approx(rng.normal(0.0, 0.5, 3))
    for i in range(10):  # loss draws in between do not move the noise stream
        link.send(beat(i))
    assert link.counts["out"][0] == 10 and 0 < link.counts["out"][1] < 10
    assert link.gps_noise_m(1.0) == pytest.approx(rng.normal(0.0, 1.0, 3))


def test_each_message_type_meets_the_same_losses_however_others_interleave(pair):
    """The n-th heartbeat's fate depends on the seed and n only."""
    fates = []
    for others in (0, 3):
        link, ground = pair(loss_out=0.5, seed=11)
        for i in range(30):
            for _ in range(others):
                link.send(mav.MAVLink_system_time_message(i, i))
            link.send(beat(i))
        fates.append(received(ground))
    assert fates[0] == fates[1] and 3 < len(fates[0]) < 27
