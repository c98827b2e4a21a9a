"""What the fuzz tests share: their budget, and Hypothesis strategies for MAVLink
messages with any field values a packet can carry.

Each fuzz test runs :data:`EXAMPLES` examples (150: CI stays fast); a longer run sets
``UAVSENSE_FUZZ_EXAMPLES``, e.g. ``UAVSENSE_FUZZ_EXAMPLES=5000 pytest -k fuzz``.
"""

from __future__ import annotations

import os
import string
from typing import Any

from hypothesis import strategies as st

from mavlink_bridge.dialect import mav

EXAMPLES = int(os.environ.get("UAVSENSE_FUZZ_EXAMPLES", "150"))

_INT_RANGES = {
    f"{sign}int{bits}_t": (
        (0, 2**bits - 1) if sign == "u" else (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1)
    )
    for sign in ("u", "")
    for bits in (8, 16, 32, 64)
}


def _scalar(kind: str) -> st.SearchStrategy[Any]:
    if kind == "float":
        return st.floats(width=32)  # NaN and infinities included
    if kind == "double":
        return st.floats()
    lo, hi = _INT_RANGES[kind]
    # The edges and small numbers (ids, enums) more often than the huge middle.
    return st.one_of(st.integers(lo, min(hi, 300)), st.sampled_from([lo, hi]), st.integers(lo, hi))


def _field(kind: str, length: int) -> st.SearchStrategy[Any]:
    if kind == "char":  # text, and any bytes a broken sender may put there
        size = max(length, 1)
        return st.one_of(st.text(string.printable, max_size=size).map(str.encode),
                         st.binary(max_size=size))  # fmt: skip
    if length:
        return st.lists(_scalar(kind), min_size=length, max_size=length)
    return _scalar(kind)


def message_of(name: str) -> st.SearchStrategy[Any]:
    """A ``MAVLink_<name>_message`` with every field drawn from its whole range."""
    cls = getattr(mav, f"MAVLink_{name.lower()}_message")
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    fields = [
        _field(kind, lengths[f]) for f, kind in zip(cls.fieldnames, cls.fieldtypes, strict=True)
    ]
    return st.tuples(*fields).map(lambda values: cls(*values))


def messages(names: list[str]) -> st.SearchStrategy[Any]:
    """One message of any of the types ``names``."""
    return st.sampled_from(sorted(names)).flatmap(message_of)


def damaged(draw: st.DrawFn, packet: bytes) -> bytes:
    """``packet`` as sent (twice as likely), with up to 4 bytes flipped, or noise in
    its place: for an ``@st.composite`` strategy's ``draw``."""
    data = bytearray(packet)
    kind = draw(st.sampled_from(["whole", "whole", "flipped", "noise"]))
    if kind == "flipped":
        for i in draw(st.lists(st.integers(0, len(data) - 1), min_size=1, max_size=4)):
            data[i] ^= draw(st.integers(1, 255))
    elif kind == "noise":
        data = bytearray(draw(st.binary(min_size=1, max_size=280)))
    return bytes(data)
