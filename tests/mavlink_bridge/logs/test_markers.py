"""Photo markers: exact poses through STATUSTEXT chunks, and nobody else's text taken."""

import pytest

from mavlink_bridge.dialect import mav
from mavlink_bridge.logs.markers import MARKER_PREFIX, MarkerReader, encode_marker
from mavlink_bridge.logs.records import PhotoMarker


def _parsed(packets: list[bytes]) -> list:
    parser = mav.MAVLink(None)
    return [parser.parse_char(bytearray(p)) for p in packets]


def _marker(**kw) -> PhotoMarker:
    base = dict(time_s=0.0, step=12, uav=3, photo=40, north_m=0.1 + 0.2, east_m=-1e-300,
                up_m=17.000000000000004, lattice=(5, 7, 2))  # fmt: skip
    base.update(kw)
    return PhotoMarker(**base)


def test_a_marker_reads_back_bit_for_bit_from_its_chunks():
    encoder = mav.MAVLink(None, srcSystem=245, srcComponent=190)
    marker = _marker()
    packets = encode_marker(encoder, marker, text_id=9)
    msgs = _parsed(packets)
    assert len(msgs) > 1 and all(m.get_type() == "STATUSTEXT" and m.id == 9 for m in msgs)
    assert [m.chunk_seq for m in msgs] == list(range(len(msgs)))
    reader = MarkerReader()
    got = [reader.feed(m, 5.0) for m in msgs]
    assert got[:-1] == [None] * (len(msgs) - 1)
    assert got[-1] == _marker(time_s=5.0)  # floats equal exactly (0.1 + 0.2, not 0.3)
    assert got[-1].north_m == 0.1 + 0.2 != 0.3


def test_a_marker_without_a_lattice_pose_and_one_whose_text_fills_whole_chunks():
    encoder = mav.MAVLink(None, srcSystem=245, srcComponent=190)
    reader = MarkerReader()
    for marker in (_marker(lattice=None), _marker(north_m=1.0, east_m=2.0, up_m=3.0)):
        *first, last = _parsed(encode_marker(encoder, marker, text_id=1))
        for m in first:
            assert reader.feed(m, 0.0) is None
        assert reader.feed(last, 0.0) == marker
    # a text exactly a multiple of 50 characters long ends with an empty chunk
    for step in range(100):
        msgs = _parsed(encode_marker(encoder, _marker(step=step), text_id=2))
        text = "".join(m.text for m in msgs)
        assert len(msgs) == len(text) // 50 + 1 and len(msgs[-1].text) < 50


def test_interleaved_markers_of_two_uavs_and_a_lost_first_chunk():
    a = mav.MAVLink(None, srcSystem=245, srcComponent=190)
    b = mav.MAVLink(None, srcSystem=246, srcComponent=190)
    ma, mb = _marker(uav=0), _marker(uav=1)
    pa, pb = _parsed(encode_marker(a, ma, 1)), _parsed(encode_marker(b, mb, 1))
    reader = MarkerReader()
    out = [reader.feed(m, 0.0) for pair in zip(pa, pb, strict=True) for m in pair]
    assert [m for m in out if m is not None] == [ma, mb]
    lost = MarkerReader()
    assert [lost.feed(m, 0.0) for m in pa[1:]] == [None] * (len(pa) - 1)


@pytest.mark.parametrize(
    "text",
    ["PreArm: GPS not healthy", MARKER_PREFIX + "step=1 uav=0", MARKER_PREFIX + "step=x"],
)
def test_other_texts_are_not_markers(text):
    sender = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    (msg,) = _parsed([sender.statustext_encode(6, text.encode(), 0, 0).pack(sender)])
    assert MarkerReader().feed(msg, 0.0) is None
