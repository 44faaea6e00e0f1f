"""ArduCopter's GUIDED and GUIDED_NOGPS, as ``plant-sitl --autopilot ardupilot`` flies them.

Pure (no I/O). What ArduCopter's ``mode_guided.cpp`` does with the offboard's setpoints, in
small (``GuidedSettings`` holds its parameters):

* entered, GUIDED holds where it is (on the ground: motors at idle) until a setpoint comes;
  MAV_CMD_NAV_TAKEOFF climbs (the commander's take-off behaviour) and then holds;
* SET_ATTITUDE_TARGET: an attitude with body-rate feed-forward, or body rates alone, with
  the thrust field read as ArduCopter reads it: as thrust (fraction of the maximum) when
  GUID_OPTIONS bit 3 is set, else as a climb rate (0.5 holds the altitude, 1 climbs at
  WPNAV_SPEED_UP, 0 descends at WPNAV_SPEED_DN). Thrust as thrust is angle-boosted as
  ``ModeGuided::angle_control_run`` does (``set_throttle_out(thrust, true, ...)``, hence
  ``AC_AttitudeControl_Multi::get_throttle_boosted``: thrust / cos tilt, ``plant_sitl.motors
  .angle_boost``) unless ATC_ANGLE_BOOST is 0. With no new one for GUID_TIMEOUT
  (``ModeGuided::angle_control_run``), the vehicle levels at the target's heading, with zero
  body rates and climb rate 0: it holds its altitude, also after a thrust target;
* SET_POSITION_TARGET_LOCAL_NED (GUIDED only; GUIDED_NOGPS ignores them): a position target is
  held for good; after GUID_TIMEOUT (``ModeGuided::velaccel_control_run``,
  ``posvelaccel_control_run``, ``pos_control_run``) the velocity and acceleration targets are
  zeroed and the yaw rate stops: velocity and acceleration targets brake to a stop and hold
  where the vehicle stopped; a position with velocity keeps flying to the position, without
  the feed-forward (:meth:`GuidedFlight.timed_out`);
* on the ground, a setpoint that does not climb (thrust or climb rate not positive) keeps the
  motors at idle, as ArduCopter's ground handling;
* MAV_CMD_CONDITION_YAW turns the heading of the position, velocity and acceleration targets
  (``plant_sitl.guided_moves.FixedYaw``) until the next target, which sets its own yaw
  (``ModeGuided::set_yaw_state``); MAV_CMD_DO_CHANGE_SPEED's horizontal speed
  (``ModeGuided::set_speed_NE_ms``) limits how fast a position target is flown to
  (``guided_moves.speed_limited``), as WPNAV_SPEED limits its waypoint controller.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from plant_sitl.arducopter import GUIDED_NOGPS_BEHAVIOUR
from plant_sitl.autopilot import AttitudeSetpoint, Setpoint
from plant_sitl.flight import FlightModes, OffboardSetpoint
from plant_sitl.guided_moves import FixedYaw, speed_limited
from plant_sitl.mission_exec import MissionSettings
from plant_sitl.motors import angle_boost
from plant_sitl.navigator import LOITER, TAKEOFF
from plant_sitl.rotation import rotation_matrix, yaw_from_quat
from quadlink import px4

BRAKE_DONE_M_S = 0.1
"""Braking after a velocity target timed out: below this speed the vehicle holds where it is
(ArduCopter's position controller holds the target its zero-velocity shaping stops at)."""

GUIDED_OPTION_THRUST_AS_THRUST = 8
"""GUID_OPTIONS bit 3: SET_ATTITUDE_TARGET's thrust is thrust, not a climb rate."""


@dataclass(frozen=True)
class GuidedSettings:
    """GUIDED's parameters (SI; ArduCopter's parameter in brackets, in its units there)."""

    options: int = 0  # [GUID_OPTIONS]
    timeout_s: float = 3.0  # [GUID_TIMEOUT]
    speed_up_m_s: float = 2.5  # [WPNAV_SPEED_UP, cm/s]
    speed_down_m_s: float = 1.5  # [WPNAV_SPEED_DN, cm/s]
    angle_boost: int = 1  # [ATC_ANGLE_BOOST]

    @property
    def thrust_as_thrust(self) -> bool:
        """True when SET_ATTITUDE_TARGET's thrust is read as thrust (GUID_OPTIONS bit 3)."""
        return bool(int(self.options) & GUIDED_OPTION_THRUST_AS_THRUST)


def climb_rate_from_thrust(thrust: float, settings: GuidedSettings) -> float:
    """ArduCopter's climb rate (m/s, up) for SET_ATTITUDE_TARGET's thrust field when it is not
    read as thrust: 0.5 holds, above climbs up to WPNAV_SPEED_UP, below descends up to
    WPNAV_SPEED_DN."""
    t = min(max(float(thrust), 0.0), 1.0)
    if t >= 0.5:
        return (t - 0.5) * 2.0 * settings.speed_up_m_s
    return -(0.5 - t) * 2.0 * settings.speed_down_m_s


def _velocity_only(sp: Setpoint) -> bool:
    return all(math.isnan(c) for c in sp.p_ned)


class GuidedFlight(FlightModes):
    """The vehicle's loops in ArduCopter's flavour: the built-in modes as ``FlightModes``, and
    GUIDED's setpoints with their timeouts (module docstring)."""

    guided = True

    def __init__(self, autopilot, navigator=None, settings: GuidedSettings | None = None) -> None:
        super().__init__(autopilot, navigator)
        self.settings = settings or GuidedSettings()
        self.nogps = False
        self.mission_settings = MissionSettings(acceptance_radius_m=2.0, cruise_m_s=10.0)
        """ArduCopter's WPNAV_RADIUS (200 cm) and WPNAV_SPEED (1000 cm/s) defaults."""
        self.fixed_yaw: FixedYaw | None = None
        """CONDITION_YAW's turn, until the next target."""
        self.speed_xy_m_s: float | None = None
        """DO_CHANGE_SPEED's horizontal speed in GUIDED (None: the loops' limit)."""

    def offboard_target(self, setpoint, now_us: int = 0, raw_rates=None) -> None:
        """A new target (``FlightModes.offboard_target``): it sets its own heading, ending a
        CONDITION_YAW turn."""
        super().offboard_target(setpoint, now_us, raw_rates)
        if self.fixed_yaw is not None:  # a target without a yaw keeps the heading turned to
            self.autopilot.hold_heading(self.fixed_yaw.yaw_rad)
        self.fixed_yaw = None

    def condition_yaw(self, turn: FixedYaw) -> None:
        """MAV_CMD_CONDITION_YAW: turn the target's heading as ``turn`` says."""
        self.fixed_yaw = turn

    def engage(self, mode, p_ned, q, takeoff_alt_m: float | None = None) -> None:
        """A new behaviour; GUIDED (and GUIDED_NOGPS) start holding where the vehicle is, with
        no setpoint."""
        if mode[0] == px4.MAIN_OFFBOARD:
            self.nogps = mode == GUIDED_NOGPS_BEHAVIOUR
            self.offboard_setpoint = None
            self.target_us = None
            self.fixed_yaw = None
            self.speed_xy_m_s = None
            mode = LOITER
        elif mode == TAKEOFF:
            self.offboard_setpoint = None
        super().engage(mode, p_ned, q, takeoff_alt_m)

    def takes(self, setpoint: OffboardSetpoint) -> bool:
        """Whether GUIDED takes this kind of setpoint now (GUIDED_NOGPS: attitude only)."""
        return isinstance(setpoint, AttitudeSetpoint) or not self.nogps

    def stop(self, p_ned, now_us: int, on_ground: bool) -> None:
        """A target GUIDED cannot fly (``GCS_MAVLink_Copter.cpp``,
        ``handle_message_set_attitude_target``, calls ``mode_guided.init(true)``): it holds
        where it is (in the air; on the ground it stays idle)."""
        held = None if on_ground else Setpoint(tuple(float(c) for c in p_ned))
        self.offboard_target(held, now_us)

    def timed_out(self, sp: Setpoint, p_ned, v_ned) -> Setpoint:
        """What a position/velocity/acceleration target becomes after GUID_TIMEOUT (module
        docstring): velocity and acceleration zeroed, no yaw rate; without a position, braking
        (zero velocity) until slower than BRAKE_DONE_M_S, then a hold where it is."""
        if _velocity_only(sp) and float(np.linalg.norm(v_ned)) > BRAKE_DONE_M_S:
            return Setpoint(v_ned=(0.0, 0.0, 0.0), yaw_rad=sp.yaw_rad)
        p = tuple(float(c) for c in p_ned) if _velocity_only(sp) else sp.p_ned
        self.offboard_setpoint = Setpoint(p, yaw_rad=sp.yaw_rad)
        return self.offboard_setpoint

    def fly_guided(
        self, p_ned, v_ned, q, w_body, dt_s: float, now_us: int, on_ground: bool
    ) -> tuple[float, np.ndarray, tuple[int, int] | None]:
        """``(thrust_n, torque_nm, next_behaviour)`` in GUIDED for the estimate."""
        sp = self.offboard_setpoint
        ap = self.autopilot
        age_s = math.inf if self.target_us is None else (now_us - self.target_us) * 1e-6
        stale = age_s > self.settings.timeout_s
        if isinstance(sp, AttitudeSetpoint):
            if stale:  # level at the target's heading, zero rates, climb rate 0
                yaw = yaw_from_quat(q if sp.q is None else np.asarray(sp.q))
                level = (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))
                return (*ap.track_climb(level, (0.0, 0.0, 0.0), 0.0, v_ned, q, w_body), None)
            if self.settings.thrust_as_thrust:
                if on_ground and sp.thrust <= 0.0:
                    return 0.0, np.zeros(3), None
                if self.settings.angle_boost:  # set_throttle_out(thrust, true, ...)
                    cos_tilt = float(rotation_matrix(q)[2, 2])
                    sp = dataclasses.replace(sp, thrust=angle_boost(sp.thrust, cos_tilt))
                return (*ap.track_attitude(sp, q, w_body), None)
            climb = climb_rate_from_thrust(sp.thrust, self.settings)
            if on_ground and climb <= 0.0:
                return 0.0, np.zeros(3), None
            return (*ap.track_climb(sp.q, sp.w_body_rad_s, climb, v_ned, q, w_body), None)
        if isinstance(sp, Setpoint):
            if stale:
                sp = self.timed_out(sp, p_ned, v_ned)
            sp = speed_limited(sp, p_ned, self.speed_xy_m_s, ap.gains.k_p_per_s)
            if self.fixed_yaw is not None:
                self.fixed_yaw = self.fixed_yaw.step(dt_s)
                sp = self.fixed_yaw.applied(sp)
            return (*ap.track(sp, p_ned, v_ned, q, w_body, dt_s), None)
        if on_ground and self.navigator.mode != TAKEOFF:
            return 0.0, np.zeros(3), None
        if self.fixed_yaw is not None and self.navigator.mode == LOITER:  # the hold, turned
            hold, _ = self.navigator.setpoint(p_ned)
            self.fixed_yaw = self.fixed_yaw.step(dt_s)
            return (*ap.track(self.fixed_yaw.applied(hold), p_ned, v_ned, q, w_body, dt_s), None)
        return self.builtin(p_ned, v_ned, q, w_body, dt_s)
