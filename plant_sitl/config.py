"""The vehicle server's configuration: links, timing, streams, failsafe, autopilot flavour."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from plant_sitl import stream_modes
from plant_sitl.commander import FAILSAFES
from plant_sitl.link import DEFAULT_LINKS
from plant_sitl.motors import HOVER_LIMITS, PX4_HOVER_RANGE, check_curve
from plant_sitl.prearm import GPS_FIXES
from plant_sitl.streams import HOME_ALT_M, HOME_LAT_DEG, HOME_LON_DEG, STREAMS
from quadlink import px4_release
from quadlink.mav import mavlink

AUTOPILOTS = ("px4", "ardupilot")
"""The autopilots the vehicle behaves as (``ServerConfig.autopilot``)."""


@dataclass(frozen=True)
class ServerConfig:
    """Links, timing, streams and failsafe of the vehicle server.

    Parameters
    ----------
    links : tuple of str
        One pymavlink URL per link; ``udpin:HOST:PORT@PUSH_HOST:PUSH_PORT`` binds and pushes
        (default: PX4 SITL's offboard and ground-station ports).
    physics_hz : float
        Physics rate in Hz; 1e6 / physics_hz must be a whole number of µs (the tick).
    rates_hz : dict of str to float
        Stream rates in Hz that override, on every link, the defaults of its mode
        (``plant_sitl.stream_modes``; 0 disables), by message name of ``STREAMS``.
    speed : float
        Simulated seconds per wall second in real-time mode (> 0; 1 is real time).
    lockstep : bool
        Let the physics wait for the actuator target answering each HIGHRES_IMU sample.
    lockstep_wait_s : float
        Wall seconds to wait for a silent lockstep partner before running on the wall clock.
    offboard_timeout_s : float
        Simulated seconds without a valid offboard setpoint after which OFFBOARD fails safe
        (PX4's COM_OF_LOSS_T; default its 1 s, ``px4_release.COM_OF_LOSS_T_S``).
    failsafe : str
        On offboard loss: "firmware" (the PX4 release's own action, ``Commander``), or the
        overrides "land" (AUTO.LAND, then disarm) or "kill" (disarm at once).
    landed_disarm_s : float
        Simulated seconds on the ground in AUTO.LAND before the automatic disarm.
    duration_s : float or None
        Simulated seconds after which ``VehicleServer.run`` returns (None: until stopped).
    system_id, component_id : int
        The vehicle's MAVLink system and component ids.
    home : tuple
        Geodetic origin of the local NED frame, (lat_deg, lon_deg, alt_m AMSL): where the
        vehicle starts (PX4 SITL's default place).
    px4_version : tuple or None
        Behave as this PX4 release, (major, minor) or (major, minor, patch), one of
        ``quadlink.px4_release.RELEASES``: what it takes from an offboard, what its
        AUTOPILOT_VERSION says (the patch given, else the one emulated). None: the default
        release (``DEFAULT_RELEASE``, 1.13, the last that takes actuator targets).
    autopilot : str
        "px4" (PX4's modes, arming and OFFBOARD) or "ardupilot" (ArduCopter's modes, arming,
        GUIDED, parameters and streams: ``plant_sitl.arducopter``, ``plant_sitl.guided``).
    motor_curve : float or None
        The true motors' curve K, relative thrust K u^2 + (1 - K) u of the normalised command
        (``plant_sitl.motors``), in [-1, 1]. None: the one the firmware's default compensation
        linearises exactly (PX4's THR_MDL_FAC 0, ArduCopter's MOT_THST_EXPO 0.65).
    hover_thrust : float or None
        MPC_THR_HOVER (PX4: a setting, within [0.1, 0.8]) or MOT_THST_HOVER's initial value
        (ArduCopter: then learned in flight; within [0.125, 0.6875]). None: the true hover
        thrust, weight over maximum thrust.
    imu_integ_rate_hz : float
        PX4's ``IMU_INTEG_RATE`` (Hz, default 200): HIGHRES_IMU goes out at most this often
        (``plant_sitl.stream_modes``).
    highres_imu : bool
        False: an ArduPilot build for a board with 1 MB of flash, which leaves HIGHRES_IMU out
        (``plant_sitl.stream_modes.ARDUPILOT_STREAMABLE``); ArduPilot only.
    battery_charge : float
        The battery's charge at start, 0-1 (``plant_sitl.battery``): below PX4's
        BAT_CRIT_THR or ArduPilot's BATT_* thresholds the pre-arm checks refuse arming.
    gps_fix : str
        The GPS receiver's fix, a key of ``plant_sitl.prearm.GPS_FIXES``: "3d" (default) or
        "none" (a receiver without a fix: no home, no global position for the firmware's
        checks, arming refused where a position is needed).
    """

    links: tuple[str, ...] = DEFAULT_LINKS
    physics_hz: float = 1000.0
    rates_hz: dict[str, float] = field(default_factory=dict)
    speed: float = 1.0
    lockstep: bool = False
    lockstep_wait_s: float = 1.0
    offboard_timeout_s: float = px4_release.COM_OF_LOSS_T_S
    failsafe: str = "firmware"
    landed_disarm_s: float = 0.5
    duration_s: float | None = None
    system_id: int = 1
    component_id: int = mavlink.MAV_COMP_ID_AUTOPILOT1
    home: tuple[float, float, float] = (HOME_LAT_DEG, HOME_LON_DEG, HOME_ALT_M)
    px4_version: tuple[int, ...] | None = None
    autopilot: str = "px4"
    motor_curve: float | None = None
    hover_thrust: float | None = None
    imu_integ_rate_hz: float = 200.0
    highres_imu: bool = True
    battery_charge: float = 1.0
    gps_fix: str = "3d"

    def __post_init__(self) -> None:
        if self.autopilot not in AUTOPILOTS:
            raise ValueError(f"unknown autopilot {self.autopilot!r}: use px4 or ardupilot")
        if self.autopilot == "ardupilot" and self.px4_version is not None:
            raise ValueError("a PX4 version is for --autopilot px4 only")
        if not self.highres_imu and self.autopilot != "ardupilot":
            raise ValueError(
                "a board without HIGHRES_IMU is an ArduPilot build's: give "
                "--autopilot ardupilot (PX4 streams it on every board)"
            )
        if self.gps_fix not in GPS_FIXES:
            raise ValueError(f"unknown GPS fix {self.gps_fix!r}: use {', '.join(GPS_FIXES)}")
        if not (math.isfinite(self.battery_charge) and 0.0 <= self.battery_charge <= 1.0):
            raise ValueError(f"--battery-charge must be within [0, 1], got {self.battery_charge}")
        if not (math.isfinite(self.imu_integ_rate_hz) and self.imu_integ_rate_hz > 0):
            raise ValueError(f"IMU_INTEG_RATE must be > 0 Hz, got {self.imu_integ_rate_hz}")
        if self.px4_version is not None:
            px4_release.release(self.px4_version[:2])
        if self.motor_curve is not None:
            check_curve("--motor-curve", self.motor_curve)
        if self.hover_thrust is not None:
            low, high = PX4_HOVER_RANGE if self.autopilot == "px4" else HOVER_LIMITS
            if not (math.isfinite(self.hover_thrust) and low <= self.hover_thrust <= high):
                raise ValueError(f"--hover-thrust must be within [{low:g}, {high:g}] for "
                                 f"{self.autopilot}, got {self.hover_thrust}")  # fmt: skip
        if not (math.isfinite(self.physics_hz) and self.physics_hz > 0):
            raise ValueError(f"physics rate must be > 0 Hz, got {self.physics_hz}")
        if (1e6 / self.physics_hz) != round(1e6 / self.physics_hz):
            raise ValueError(
                f"physics rate {self.physics_hz} Hz gives no whole number of µs per tick: "
                "use e.g. 1000, 500 or 2000 Hz"
            )
        if not (math.isfinite(self.speed) and self.speed > 0):
            raise ValueError(f"--speed must be > 0, got {self.speed}")
        if self.failsafe not in FAILSAFES:
            raise ValueError(
                f"unknown failsafe {self.failsafe!r}: use 'firmware', 'land' or 'kill'"
            )
        if not self.offboard_timeout_s > 0:
            raise ValueError(f"offboard timeout must be > 0 s, got {self.offboard_timeout_s}")
        if not self.links:
            raise ValueError("the vehicle needs at least one MAVLink link")
        for url in self.links:
            if stream_modes.split_mode(url)[1] is not None and self.autopilot == "ardupilot":
                raise ValueError(
                    f"link {url!r}: stream modes are PX4's; an ArduPilot link "
                    "streams nothing but its heartbeat until asked"
                )
        lat, lon, alt = self.home
        if not (abs(lat) <= 89.0 and abs(lon) <= 180.0 and math.isfinite(alt)):
            raise ValueError(
                f"home {self.home} must be latitude -89..89, longitude -180..180 degrees and "
                "a finite altitude in metres"
            )
        unknown = sorted(set(self.rates_hz) - set(STREAMS))
        if unknown:
            raise ValueError(
                f"unknown stream(s) {', '.join(unknown)}; streamable: {', '.join(STREAMS)}"
            )

    @property
    def px4(self) -> px4_release.Px4Release:
        """The PX4 release emulated (``px4_version``; meaningless for ArduPilot)."""
        key = px4_release.DEFAULT_RELEASE if self.px4_version is None else self.px4_version[:2]
        emulated = px4_release.release(key)
        if self.px4_version is not None and len(self.px4_version) == 3:
            return replace(emulated, version=tuple(self.px4_version))
        return emulated
