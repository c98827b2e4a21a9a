"""Fuzzing the log readers: random bytes behind each format's first bytes, and the
shipped logs cut short and with bytes flipped, are read to the end or refused with a
LogError — never another exception — in bounded time. Budget: :mod:`tests.fuzzing`."""

import time

from hypothesis import given, settings
from hypothesis import strategies as st

from mavlink_bridge.errors import LogError
from mavlink_bridge.logs import open_log
from tests.conftest import ROOT
from tests.fuzzing import EXAMPLES

LOGS = ROOT / "tests" / "data" / "logs"
# Each log's head (the readers' format headers and first messages): a cut anywhere in
# it, or past it, exercises every reader's framing.
HEADS = {
    name: (LOGS / name).read_bytes()[:200_000]
    for name in ("arducopter-sitl-survey.tlog", "arducopter-sitl-survey.BIN",
                 "arduplane-sample.BIN", "px4-sample.ulg")
}  # fmt: skip
MAGICS = [b"ULog\x01\x12\x35", b"\xa3\x95", (1_700_000_000_000_000).to_bytes(8, "big") + b"\xfd"]
READ_S = 10.0  # per example, on a loaded 2-core machine


@st.composite
def damaged_logs(draw):
    """A shipped log's head, cut at any point, with up to 8 bytes changed; or noise
    behind a format's first bytes."""
    if draw(st.integers(0, 3)) == 0:
        return draw(st.sampled_from(MAGICS)) + draw(st.binary(max_size=4096))
    data = bytearray(HEADS[draw(st.sampled_from(sorted(HEADS)))])
    data = data[: draw(st.integers(1, len(data)))]
    for _ in range(draw(st.integers(0, 8))):
        data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
    return bytes(data)


@settings(max_examples=EXAMPLES, deadline=None)
@given(data=damaged_logs())
def test_a_damaged_log_is_read_or_refused_with_a_log_error(data, tmp_path_factory):
    path = tmp_path_factory.mktemp("damaged") / "flight.log"
    path.write_bytes(data)
    t0 = time.monotonic()
    try:
        for _ in open_log(path).records():
            pass
    except LogError as exc:
        assert str(exc).startswith(str(path)), exc
    took_s = time.monotonic() - t0
    assert took_s < READ_S, f"{len(data)} bytes took {took_s:.1f} s"
