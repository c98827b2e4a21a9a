"""The .tlog we write is the format pymavlink (and so MAVExplorer, QGC) reads."""

import pytest

from mavlink_bridge.dialect import mav, mavlink2_connection
from mavlink_bridge.logs import TlogWriter, read_tlog


def _packets(system: int, n: int) -> list[bytes]:
    m = mav.MAVLink(None, srcSystem=system, srcComponent=1)
    out = []
    for i in range(n):
        msg = m.global_position_int_encode(i * 100, 473977420 + i, 85455940, 488000 + i * 10,
                                           i * 10, 0, 0, 0, 0)  # fmt: skip
        out.append(msg.pack(m))
        out.append(m.heartbeat_encode(2, 12, 0, 0, 0).pack(m))
    return out


def test_records_read_back_with_pymavlink_in_order_with_their_timestamps(tmp_path):
    path = tmp_path / "a.tlog"
    w = TlogWriter(path)
    for k, packet in enumerate(_packets(3, 5)):
        w.write(packet, unix_time_s=1_700_000_000.0 + k * 0.25)
    w.close()
    log = mavlink2_connection(str(path))
    got = []
    while (msg := log.recv_match()) is not None:
        got.append((msg.get_type(), msg.get_srcSystem(), msg._timestamp))
    log.close()
    assert [g[0] for g in got] == ["GLOBAL_POSITION_INT", "HEARTBEAT"] * 5
    assert all(g[1] == 3 for g in got)
    assert [g[2] for g in got] == pytest.approx([1_700_000_000.0 + k * 0.25 for k in range(10)])


def test_read_tlog_gives_one_vehicles_track(tmp_path):
    path = tmp_path / "b.tlog"
    w = TlogWriter(path)
    for a, b in zip(_packets(1, 4), _packets(2, 4), strict=True):
        w.write(a)
        w.write(b)
    w.close()
    track = read_tlog(path, system=2)
    assert track.system == 2 and len(track) == 4
    assert track.lat_deg[-1] == pytest.approx(47.3977423)
    assert list(track.alt_rel_m) == pytest.approx([0.0, 0.01, 0.02, 0.03])
    assert read_tlog(path).system == 1  # the first vehicle heard


def test_a_log_without_positions_says_so(tmp_path):
    path = tmp_path / "c.tlog"
    w = TlogWriter(path)
    w.close()
    with pytest.raises(ValueError, match="no GLOBAL_POSITION_INT"):
        read_tlog(path)
