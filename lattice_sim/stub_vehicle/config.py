"""How one stub vehicle is set up: :class:`StubConfig`.

Its own module so that the autopilot, the telemetry and the I/O loop can all read it
without importing one another; :mod:`.vehicle` re-exports it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lattice_sim.stub_vehicle.firmware import FIRMWARES
from lattice_sim.stub_vehicle.flavours import FLAVOURS, Setting
from lattice_sim.stub_vehicle.frames import PX4_SITL_HOME, GeoPoint
from lattice_sim.stub_vehicle.kinematics import Limits
from lattice_sim.stub_vehicle.link import Faults

__all__ = ["StubConfig"]


@dataclass(frozen=True)
class StubConfig:
    """How one stub vehicle is set up.

    Parameters
    ----------
    instance : int
        System id is ``instance + 1``; the default link sends to ``14540 + instance``.
    flavour : {"px4", "ardupilot"}
        Heartbeat autopilot type, mode numbers and the autopilot's habits (see
        :mod:`lattice_sim.stub_vehicle.flavours`).
    speedup : float
        Vehicle time runs this many times faster than wall time.
    connect : tuple of str
        pymavlink endpoints (``udpout:HOST:PORT``, ``udpin:HOST:PORT``); empty means
        ``udpout:127.0.0.1:14540+instance``.
    home_lat_deg, home_lon_deg, home_alt_amsl_m : float
        Home (:data:`~lattice_sim.stub_vehicle.frames.PX4_SITL_HOME` by default).
    takeoff_altitude_m, rtl_altitude_m : float
        Default take-off and return altitudes above home (PX4's MIS_TAKEOFF_ALT and
        RTL_RETURN_ALT, ArduPilot's PILOT_TKOFF_ALT and RTL_ALT).
    limits : Limits
    tick_s : float
        Wall-clock period of the loop.
    gcs_timeout_s, gcs_rtl_after_s : float
        Data-link failsafe (vehicle time): once a ground station's heartbeat was seen,
        losing it for ``gcs_timeout_s`` makes an airborne vehicle hold, and
        ``gcs_rtl_after_s`` later return to launch. Heartbeats come at 1 Hz of wall
        time, so the timeout is at least three of them, ``max(gcs_timeout_s, 3 speedup)``,
        and with injected loss at least as many as are lost in a row once in a million
        (9 at 20 %).
    low_battery : float
        Remaining charge (0–1) below which it returns to launch.
    faults : Faults
        Packet loss and latency to inject; :meth:`StubVehicle.cut_link` cuts the link.
    gps_noise_m : float
        Standard deviation of the noise on reported positions (the vehicle flies its
        true position; drawn from ``faults.seed``).
    wind_ned_m_s : (float, float, float)
        Constant wind (north, east, down; the vertical part is ignored).
    gps_fix_after_s : float
        Vehicle seconds from start without a 3-D fix (as a real GPS after boot): no
        global position, home or origin yet, and arming refused with the reason.
    arm_refusal : str
        If set, every arming attempt is refused with this STATUSTEXT (a pre-arm check
        that keeps failing).
    set_mode_command : bool
        False makes it answer MAV_CMD_DO_SET_MODE with UNSUPPORTED and change modes
        only on the SET_MODE message, as older ArduPilot firmware does.
    firmware : {"current", "legacy"}
        ``"legacy"`` (flavour ``"ardupilot"`` only) imitates ArduCopter 3.5: no
        SET_MESSAGE_INTERVAL, REQUEST_MESSAGE or DO_SET_MODE (``set_mode_command`` is
        then False whatever it says), streams by REQUEST_DATA_STREAM only, missions
        that ignore ``mission_type``, the FENCE_POINT geofence (see
        :mod:`lattice_sim.stub_vehicle.firmware`).
    signing_key : bytes, optional
        A 32-byte MAVLink 2 signing key: everything sent is signed, and every packet
        received unsigned (but RADIO_STATUS), wrongly signed or replayed is dropped, a
        STATUSTEXT saying so (at most one a second). Never shown in its repr.
    """

    instance: int = 0
    flavour: str = "px4"
    speedup: float = 1.0
    connect: tuple[str, ...] = ()
    home_lat_deg: float = PX4_SITL_HOME.lat_deg
    home_lon_deg: float = PX4_SITL_HOME.lon_deg
    home_alt_amsl_m: float = PX4_SITL_HOME.alt_amsl_m
    takeoff_altitude_m: float = 2.5
    rtl_altitude_m: float = 30.0
    limits: Limits = field(default_factory=Limits)
    tick_s: float = 0.005
    gcs_timeout_s: float = 5.0
    gcs_rtl_after_s: float = 10.0
    low_battery: float = 0.15
    faults: Faults = field(default_factory=Faults)
    gps_noise_m: float = 0.0
    wind_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gps_fix_after_s: float = 0.0
    arm_refusal: str = ""
    set_mode_command: bool = True
    firmware: str = "current"
    signing_key: bytes | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.flavour not in FLAVOURS:
            raise ValueError(f"flavour {self.flavour!r} is not one of {', '.join(FLAVOURS)}")
        if not self.speedup > 0:
            raise ValueError(f"speedup must be positive, got {self.speedup!r}")
        if self.gps_noise_m < 0:
            raise ValueError(f"gps_noise_m must be >= 0, got {self.gps_noise_m!r}")
        if not 0 <= self.instance < 254:
            raise ValueError(f"instance must be in [0, 253], got {self.instance!r}")
        if self.firmware not in FIRMWARES:
            raise ValueError(f"firmware {self.firmware!r} is not one of {', '.join(FIRMWARES)}")
        if self.signing_key is not None and len(self.signing_key) != 32:
            raise ValueError(f"signing_key must be 32 bytes, got {len(self.signing_key)}")
        if self.firmware == "legacy" and self.flavour != "ardupilot":
            raise ValueError(
                f"firmware 'legacy' (ArduCopter 3.5) needs flavour 'ardupilot', "
                f"got {self.flavour!r}"
            )

    @property
    def legacy(self) -> bool:
        """It imitates ArduCopter 3.5 (``firmware="legacy"``)."""
        return self.firmware == "legacy"

    @property
    def do_set_mode(self) -> bool:
        """MAV_CMD_DO_SET_MODE is carried out (legacy firmware has none)."""
        return self.set_mode_command and not self.legacy

    @property
    def system_id(self) -> int:
        return self.instance + 1

    @property
    def endpoints(self) -> tuple[str, ...]:
        return self.connect or (f"udpout:127.0.0.1:{14540 + self.instance}",)

    @property
    def home(self) -> GeoPoint:
        return GeoPoint(self.home_lat_deg, self.home_lon_deg, self.home_alt_amsl_m)

    @property
    def settings(self) -> dict[Setting, float]:
        """The parameter-backed settings this configuration gives (SI units)."""
        return {
            Setting.TAKEOFF_ALT_M: self.takeoff_altitude_m,
            Setting.RTL_ALT_M: self.rtl_altitude_m,
            Setting.HORIZONTAL_SPEED_M_S: self.limits.horizontal_speed_m_s,
        }
