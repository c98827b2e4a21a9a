"""Each shipped real log gives a plausible track; the survey's .tlog and .BIN agree."""

import numpy as np
import pytest

from mavlink_bridge.frames import Anchor
from mavlink_bridge.logs.track import read_track

# (file, home lat/lon, samples, max height above home in m, duration in s)
SHIPPED = [
    ("arducopter-sitl-survey.tlog", (40.19135, -8.41513), 1155, (21.5, 22.0), (230, 240)),
    ("arducopter-sitl-survey.BIN", (40.19135, -8.41513), 1963, (21.5, 22.0), (190, 200)),
    ("px4-sample.ulg", (63.41706, 10.40822), 32, (0.4, 2.0), (6.0, 6.5)),
    ("arduplane-sample.BIN", (-35.36263, 149.16531), 23, (-1.0, 1.0), (0.8, 1.0)),
]


@pytest.mark.parametrize(("name", "home", "n", "top_m", "duration_s"), SHIPPED)
def test_a_shipped_log_reads_as_a_plausible_track(shipped_log, name, home, n, top_m, duration_s):
    track = read_track(shipped_log(name))
    assert len(track) == n
    assert np.all(np.diff(track.time_s) >= 0)
    assert duration_s[0] < track.time_s[-1] - track.time_s[0] < duration_s[1]
    assert 1.4e9 < track.time_s[0] < 1.9e9  # Unix time (GPS or ground-station clock)
    fix = np.isfinite(track.lat_deg)
    assert fix.mean() > 0.95
    anchor = Anchor(home[0], home[1], 0.0)
    ne = np.array([anchor.to_local(la, lo, 0.0)[:2] for la, lo in
                   zip(track.lat_deg[fix], track.lon_deg[fix], strict=True)])  # fmt: skip
    assert np.abs(ne).max() < 100.0  # within 100 m of home
    assert top_m[0] < np.nanmax(track.alt_rel_m) < top_m[1]


def _path_m(track, anchor: Anchor) -> np.ndarray:
    """Airborne positions (north, east, up from home), shape (n, 3)."""
    up = track.alt_rel_m
    keep = np.isfinite(track.lat_deg) & (up > 1.0)
    ne = [anchor.to_local(la, lo, anchor.alt_amsl_m)[:2]
          for la, lo in zip(track.lat_deg[keep], track.lon_deg[keep], strict=True)]  # fmt: skip
    return np.column_stack([np.array(ne), up[keep]])


def _distance_to_path(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Each point's distance to the polyline ``path`` (time plays no part: the two
    logs' clocks differ by a drifting second)."""
    a, ab = path[:-1], np.diff(path, axis=0)
    t = np.einsum("pij,ij->pi", points[:, None, :] - a[None], ab) / np.maximum(
        np.einsum("ij,ij->i", ab, ab), 1e-12
    )
    foot = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]
    return np.linalg.norm(foot - points[:, None, :], axis=2).min(axis=1)


def test_the_surveys_tlog_and_bin_give_the_same_track_within_gps_resolution(shipped_log):
    anchor = Anchor(40.19135, -8.41513, 60.0)
    tlog = _path_m(read_track(shipped_log("arducopter-sitl-survey.tlog")), anchor)
    bin_ = _path_m(read_track(shipped_log("arducopter-sitl-survey.BIN")), anchor)
    assert len(tlog) > 900 and len(bin_) > 1800
    # both ways: every airborne sample of one lies on the other's path (GPS positions
    # are 1e-7 degrees, 1.1 cm; the two logs sample the EKF at different instants)
    assert _distance_to_path(bin_, tlog).max() < 0.1
    assert _distance_to_path(tlog, bin_).max() < 0.1
    assert np.ptp(tlog[:, 0]) > 50 and np.ptp(tlog[:, 1]) > 50  # the whole 50 m field
