"""The mission file's own sections: ``[mission]``, ``[field]``, ``[planner]``, ``[team]``
and ``[vehicle]``; each key declared once, with its range and help.

(``[lattice]``, ``[sensor]`` and ``[mapping]`` are the core's own settings types; see
:mod:`missions.config`.)
"""

from __future__ import annotations

from dataclasses import dataclass

from autonomy.comm import CommGraph
from autonomy.fusion import FusionParams
from autonomy.lattice import Field
from autonomy.params import check_settings, same_as, setting
from autonomy.team import Rounds, Sharing
from lattice_sim.stub_vehicle import PX4_SITL_HOME
from missions.link_loss import LINK_LOSS_POLICIES

__all__ = [
    "PLANNERS",
    "FieldSection",
    "MissionSection",
    "PlannerSection",
    "TeamSection",
    "VehicleSection",
]

PLANNERS = ("ig", "igd", "random", "sweep")


class _Checked:
    """Sections check their declared settings when built."""

    def __post_init__(self) -> None:
        check_settings(self)


@dataclass(frozen=True)
class MissionSection(_Checked):
    name: str = setting("mission", kind=str, help="run identity (names the run folder)")
    steps: int = setting(300, kind=int, lo=0, help="decision steps (rounds) after step 0")
    seed: int = setting(0, kind=int, lo=0, help="master seed: every random choice flows from it")


@dataclass(frozen=True)
class FieldSection(_Checked):
    size_m: float = same_as(Field, "size_m")
    cells: int = same_as(Field, "cells")
    terrain: str = setting(
        "synthetic", kind=str, choices=("synthetic", "image", "mask"), help="ground truth source"
    )
    cluster_radius: float = setting(
        5.0, kind=float, lo=0.0, help="synthetic terrain: cluster radius r of the GRF"
    )
    image: str = setting("", kind="path", help="image or mask file (relative to the mission)")
    image_gsd_m: float | None = setting(
        None,
        kind=float,
        lo=0.0,
        lo_open=True,
        optional=True,
        help="metres per pixel (read from a GeoTIFF when unset)",
    )
    background_threshold: int = setting(
        8, kind=int, lo=0, hi=254, help="grayscale below which imagery is no-data background"
    )
    exg_threshold: float = setting(0.08, kind=float, lo=-2.0, hi=2.0, help="vegetation: ExG above")
    smoothing_sigma_cells: float = setting(
        1.0, kind=float, lo=0.0, help="Gaussian smoothing of the binary map, cells"
    )
    # The default anchor is where PX4 SITL (and our stub) puts home.
    origin_lat_deg: float = setting(
        PX4_SITL_HOME.lat_deg, kind=float, lo=-90.0, hi=90.0, help="latitude of the SW corner"
    )
    origin_lon_deg: float = setting(
        PX4_SITL_HOME.lon_deg, kind=float, lo=-180.0, hi=180.0, help="longitude of the SW corner"
    )
    origin_alt_amsl_m: float = setting(
        PX4_SITL_HOME.alt_amsl_m, kind=float, lo=-500.0, hi=9000.0, help="ground altitude, AMSL"
    )


@dataclass(frozen=True)
class PlannerSection(_Checked):
    kind: str = setting("ig", kind=str, choices=PLANNERS, help="the planner")
    sweep_level: int | None = setting(
        None, kind=int, lo=0, optional=True, help="sweep altitude level (default: best IG)"
    )


@dataclass(frozen=True)
class TeamSection(_Checked):
    uavs: int = setting(1, kind=int, lo=1, hi=256, help="UAVs in the team")
    # The [team] keys that feed the core's settings types reuse their declarations.
    comm_range_m: float = same_as(CommGraph, "range_m")
    comm_range_steps: float = same_as(CommGraph, "range_steps")
    comm_metric: str = same_as(CommGraph, "metric")
    sharing: str = same_as(Sharing, "mode")
    fusion: str = same_as(Sharing, "rule")
    masked: bool = same_as(Sharing, "masked")
    fusion_alpha: float = same_as(FusionParams, "alpha")
    fusion_consensus_eps: float = same_as(FusionParams, "consensus_rate")
    fusion_omega: float = same_as(FusionParams, "omega")
    fusion_clip: float = same_as(FusionParams, "eps")
    schedule: str = same_as(Rounds, "schedule")
    start: str = setting("auto", kind=str, choices=("auto", "corner", "random"), help="start poses")
    start_level: int = setting(0, kind=int, lo=0, help="start level of a lone UAV")


@dataclass(frozen=True)
class VehicleSection(_Checked):
    """How ``uavsense fly`` flies (``sim`` ignores this section)."""

    backend: str = setting("mavsdk", kind=str, choices=("mavsdk", "pymavlink"), help="bridge")
    connect: str = setting(
        "stub", kind=str, help="'stub', or one vehicle URL per UAV separated by commas"
    )
    speedup: float = setting(
        40.0, kind=float, lo=0.0, lo_open=True, hi=200.0, help="stubs: vehicle time / wall time"
    )
    stub_flavour: str = setting(
        "px4", kind=str, choices=("px4", "ardupilot"), help="stubs: autopilot family"
    )
    stub_firmware: str = setting(
        "current",
        kind=str,
        choices=("current", "legacy"),
        help="stubs: firmware generation (legacy: ArduCopter 3.5, needs stub_flavour ardupilot)",
    )
    stub_gps_noise_m: float = setting(0.0, kind=float, lo=0.0, help="stubs: GPS noise, 1 sigma")
    stub_wind_north_m_s: float = setting(
        0.0, kind=float, lo=-30.0, hi=30.0, help="stubs: constant wind from the south"
    )
    stub_wind_east_m_s: float = setting(
        0.0, kind=float, lo=-30.0, hi=30.0, help="stubs: constant wind from the west"
    )
    stub_link_loss: float = setting(
        0.0, kind=float, lo=0.0, hi=0.9, help="stubs: packet loss each way (a bad radio)"
    )
    stub_link_latency_s: float = setting(
        0.0, kind=float, lo=0.0, hi=5.0, help="stubs: delay of every packet, each way"
    )
    # Rounds are sequential (docs/method.md §5): each UAV hovers while the others move.
    stub_battery_endurance_s: float = setting(
        3600.0, kind=float, lo=0.0, lo_open=True, help="stubs: flight time on a full battery"
    )
    arrival_tolerance_m: float = setting(
        0.3,
        kind=float,
        lo=0.0,
        lo_open=True,
        hi=10.0,
        help="arrived within this 3-D distance (a real vehicle hovers to a few dm)",
    )
    stub_arrival_tolerance_m: float = setting(
        0.001,
        kind=float,
        lo=0.0,
        lo_open=True,
        hi=10.0,
        help="the same for stubs, which arrive exactly (fly = sim)",
    )
    settle_s: float = setting(
        0.0, kind=float, lo=0.0, help="vehicle seconds inside the tolerance before arrived"
    )
    connect_timeout_s: float = setting(
        10.0, kind=float, lo=0.0, lo_open=True, help="wait for a heartbeat"
    )
    ready_timeout_s: float = setting(
        60.0, kind=float, lo=0.0, lo_open=True, help="wait for position, home and GPS fix"
    )
    arm_timeout_s: float = setting(30.0, kind=float, lo=0.0, lo_open=True, help="keep trying")
    goto_timeout_s: float = setting(
        60.0, kind=float, lo=0.0, lo_open=True, help="vehicle seconds per decision step"
    )
    link_timeout_s: float = setting(
        3.0, kind=float, lo=0.0, lo_open=True, help="silence after which a vehicle is lost"
    )
    on_link_loss: str = setting(
        "wait",
        kind=str,
        choices=LINK_LOSS_POLICIES,
        help="a lost vehicle: the team waits for it (skipping its turns), goes on "
        "without it, or the mission aborts",
    )
    resume_after_failsafe: bool = setting(
        False,
        kind=bool,
        help="take back a vehicle that its own failsafe sent home (RTL, LAND) during a gap",
    )
    link_wait_s: float = setting(
        120.0,
        kind=float,
        lo=0.0,
        lo_open=True,
        help="wall seconds the mission waits with every vehicle lost before it aborts",
    )
    signing_key_file: str = setting(
        "",
        kind=str,
        help="MAVLink 2 signing: a file holding the key (64 hex digits) or a passphrase; "
        "empty: unsigned",
    )
    on_abort: str = setting(
        "rtl", kind=str, choices=("rtl", "hold", "land"), help="what vehicles do on abort"
    )
    on_finish: str = setting(
        "rtl", kind=str, choices=("rtl", "land", "hold"), help="what vehicles do at the end"
    )
    max_altitude_m: float = setting(
        120.0, kind=float, lo=0.0, lo_open=True, help="refuse lattices that climb higher"
    )
    geofence_margin_m: float = setting(
        10.0, kind=float, lo=0.0, help="fence = field ± this before arming (0: keep the fence)"
    )

    def urls(self) -> list[str] | None:
        """The vehicles' URLs, or None for stubs."""
        if self.connect.strip() == "stub":
            return None
        return [u.strip() for u in self.connect.split(",") if u.strip()]
