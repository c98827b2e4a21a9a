"""A log's format from its content, and one clear error for what is no log."""

import os

import pytest

from mavlink_bridge.errors import LogError
from mavlink_bridge.logs import open_log, sniff_format


@pytest.mark.parametrize(
    ("name", "fmt"),
    [
        ("arducopter-sitl-survey.tlog", "tlog"),
        ("arducopter-sitl-survey.BIN", "dataflash"),
        ("arduplane-sample.BIN", "dataflash"),
        ("px4-sample.ulg", "ulog"),
    ],
)
def test_each_shipped_log_is_told_by_its_first_bytes(shipped_log, tmp_path, name, fmt):
    assert sniff_format(shipped_log(name)) == fmt
    renamed = tmp_path / "renamed.tlog"  # the name does not decide
    renamed.write_bytes(shipped_log(name).read_bytes()[:4096])
    assert sniff_format(renamed) == fmt
    assert open_log(renamed).format == fmt


def test_an_empty_file_random_bytes_and_a_missing_file_say_what_they_are(tmp_path):
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    with pytest.raises(LogError, match=r"empty\.tlog: is empty \(0 bytes\)"):
        open_log(empty)
    noise = tmp_path / "noise.tlog"
    noise.write_bytes(bytes([0x11]) * 8 + os.urandom(4000))
    with pytest.raises(LogError, match=r"is not a flight log this tool reads: its first bytes 11"):
        open_log(noise)
    with pytest.raises(LogError, match="cannot be read"):
        open_log(tmp_path / "nothing.tlog")
