"""One pass over a flight log: its photos by every rule, and what ``replay.json`` says.

The records stream past once (a long log costs time, not memory); on the way the scan
counts samples, finds gaps, keeps home and the local origin, and feeds every photo rule
at once, so that the default rule can be chosen after the pass: the log's markers if it
has any, else its camera triggers, else its hovers. A log that stops being readable
part-way keeps what was read, with a warning that says where.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mavlink_bridge.errors import LogError
from mavlink_bridge.frames import Anchor
from mavlink_bridge.logs import LogReader, open_log
from mavlink_bridge.logs.gaps import GapFinder
from mavlink_bridge.logs.records import Gap, Home, LogRecord, VehicleSample
from missions.replay.photos import LoggedPhoto, ObserveRule, PhotoFinder

__all__ = ["AUTO_RULES", "LogScan", "scan_log"]

_ASK_EVERY = 2000  # records between two looks at a stop request
AUTO_RULES = (ObserveRule("markers"), ObserveRule("camera"), ObserveRule("hover"))
# A name a log's content contradicts (".tlog" holding a DataFlash log, say).
_SUFFIXES = {"tlog": (".tlog",), "ulog": (".ulg",), "dataflash": (".bin", ".log")}


@dataclass
class LogScan:
    """What one pass over a log found."""

    path: Path
    format: str
    time_base: str = "unix"
    systems: list[int] = field(default_factory=list)
    samples: int = 0
    first_s: float = math.nan
    last_s: float = math.nan
    home: Home | None = None
    origin: Home | None = None
    first_global: VehicleSample | None = None
    gaps: list[Gap] = field(default_factory=list)
    photos: dict[str, list[LoggedPhoto]] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        return self.last_s - self.first_s if self.samples else 0.0

    def anchor(self) -> Anchor | None:
        """Where the log says the vehicle's home was: HOME_POSITION (or ORGN home),
        else the local origin, else the first global position."""
        for h in (self.home, self.origin):
            if h is not None and math.isfinite(h.lat_deg):
                return Anchor(h.lat_deg, h.lon_deg, h.alt_amsl_m)
        s = self.first_global
        return None if s is None else Anchor(s.lat_deg, s.lon_deg, s.alt_amsl_m)

    def origin_anchor(self) -> Anchor | None:
        """The origin of the vehicle's local frame, where the log has it."""
        o = self.origin
        if o is None or not math.isfinite(o.lat_deg):
            return None
        return Anchor(o.lat_deg, o.lon_deg, o.alt_amsl_m)

    def to_json(self, rule: ObserveRule, photos: int) -> dict[str, Any]:
        """This log's entry of ``replay.json``."""
        return {
            "path": str(self.path),
            "format": self.format,
            "time_base": self.time_base,
            "systems": self.systems,
            "start_s": self.first_s if self.samples else None,
            "duration_s": self.duration_s,
            "samples": self.samples,
            "photos": {"count": photos, "rule": rule.describe()},
            "gaps": [
                {"after_s": g.start_s - self.first_s, "duration_s": g.duration_s} for g in self.gaps
            ],
            "warnings": self.warnings,
            "stats": self.stats,
        }


def _guarded(reader: LogReader, scan: LogScan) -> Iterator[LogRecord]:
    """The reader's records; a read error part-way ends them with a warning."""
    try:
        yield from reader.records()
    except Exception as exc:  # DFReader and pyulog raise bare Exceptions on damaged bytes
        last = f"t = {scan.last_s - scan.first_s:.1f} s" if scan.samples else "the start"
        scan.warnings.append(
            f"the log is unreadable after {scan.samples} samples (at {last}): "
            f"{type(exc).__name__}: {exc}; the rest is not read"
        )


def _note(scan: LogScan, r: LogRecord, gaps: GapFinder) -> None:
    if isinstance(r, VehicleSample):
        scan.samples += 1
        if scan.samples == 1:
            scan.first_s = r.time_s
        scan.last_s = r.time_s
        if scan.first_global is None and r.has_global:
            scan.first_global = r
        gap = gaps.feed(r)
        if gap is not None:
            scan.gaps.append(gap)
    elif isinstance(r, Home):
        if r.origin and scan.origin is None:
            scan.origin = r
        elif not r.origin and scan.home is None:
            scan.home = r


def scan_log(
    path: str | Path,
    *,
    system: int | None = None,
    rules: tuple[ObserveRule, ...] = AUTO_RULES,
    stop: Callable[[], bool] | None = None,
) -> LogScan:
    """Read a log once, finding photos by each of ``rules``.

    Parameters
    ----------
    path : str or Path
    system : int, optional
        The vehicle of a ``.tlog`` of several.
    rules : tuple of ObserveRule
    stop : callable, optional
        Asked every few thousand records; True ends the scan (a long log, a Ctrl-C).

    Raises
    ------
    LogError
        Not a log, or no position and no photo marker in it.
    KeyboardInterrupt
        ``stop()`` was true.
    """
    reader = open_log(path, system=system)
    scan = LogScan(Path(path), reader.format)
    suffix = scan.path.suffix.lower()
    if suffix and suffix not in _SUFFIXES[reader.format]:
        scan.warnings.append(f"named {suffix} but holds a {reader.format} log: read as such")
    finders = [PhotoFinder(rule) for rule in rules]
    found: list[list[LoggedPhoto]] = [[] for _ in rules]
    gaps = GapFinder()
    for k, r in enumerate(_guarded(reader, scan)):
        if stop is not None and k % _ASK_EVERY == 0 and stop():
            raise KeyboardInterrupt
        _note(scan, r, gaps)
        for finder, photos in zip(finders, found, strict=True):
            photo = finder.feed(r)
            if photo is not None:
                photos.append(photo)
    scan.time_base, scan.systems = reader.time_base, sorted(reader.systems)
    scan.warnings += getattr(reader, "warnings", [])
    scan.photos = {rule.kind: photos for rule, photos in zip(rules, found, strict=True)}
    _read_stats(reader, scan)
    if scan.samples == 0 and not scan.photos.get("markers"):
        raise LogError(
            path,
            f"holds no position of the vehicle ({_what_was_read(reader, scan)})",
            hint="a log needs GLOBAL_POSITION_INT or LOCAL_POSITION_NED (.tlog), POS or "
            "GPS (.bin), or a vehicle position topic (.ulg)",
        )
    return scan


def _read_stats(reader: LogReader, scan: LogScan) -> None:
    stats = getattr(reader, "stats", None)
    if stats is None:
        return
    scan.stats = {
        "records": stats.records,
        "bytes_read": stats.bytes_read,
        "bytes_total": stats.bytes_total,
        "skipped_bytes": stats.skipped_bytes,
        "bad_packets": stats.bad_packets,
    }
    if stats.truncated_at is not None:
        scan.warnings.append(
            f"the log ends mid-record at byte {stats.truncated_at} of {stats.bytes_total}: "
            "the last record is cut short (read up to it)"
        )
    if stats.skipped_bytes:
        scan.warnings.append(f"{stats.skipped_bytes} bytes that are no record were skipped")
    if stats.bad_packets:
        scan.warnings.append(f"{stats.bad_packets} packets that do not decode were skipped")


def _what_was_read(reader: LogReader, scan: LogScan) -> str:
    stats = getattr(reader, "stats", None)
    last = f"; {scan.warnings[-1]}" if scan.warnings else ""
    if stats is not None:
        kinds = ", ".join(sorted(stats.types)) or "none"
        return (
            f"read {stats.records} records, {stats.bytes_read} of {stats.bytes_total} bytes; "
            f"message types: {kinds}{last}"
        )
    return f"read it as {reader.format}{last}"
