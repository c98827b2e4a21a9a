"""Files that are whole or absent: written beside their place, then renamed onto it.

``os.replace`` is atomic on POSIX and Windows, so a reader, a crash or a signal
between the two never leaves half a file under the real name: at worst the old one
stays. Every output of a run or an experiment that is written in one go (not appended
row by row) goes through :func:`replacing`.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

__all__ = ["replacing", "write_text"]


@contextlib.contextmanager
def replacing(path: Path) -> Iterator[Path]:
    """A temporary path beside ``path`` (same suffix, so that writers that go by it
    still do: ``.npz``, ``.png``); renamed onto ``path`` when the block ends normally,
    removed otherwise."""
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_text(path: Path, text: str) -> None:
    """``path.write_text(text)`` (UTF-8), whole or not at all."""
    with replacing(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
