"""The vehicle's own loops at work: the built-in modes and the OFFBOARD setpoints they fly.

Joins the navigator (what each built-in mode flies) and the autopilot (the loops) for the
server, which hands in the estimate once per tick and applies the thrust and torque. In
OFFBOARD the latest setpoint decides who flies: an actuator target drives the motors directly
(the paper's controller); a position/velocity/acceleration target (SET_POSITION_TARGET_LOCAL_NED)
or an attitude/body-rate target (SET_ATTITUDE_TARGET) is flown by the vehicle's loops, as PX4
does. Pure: no I/O.
"""

from __future__ import annotations

import numpy as np

from plant_sitl.autopilot import AttitudeSetpoint, BuiltinAutopilot, Setpoint
from plant_sitl.commander import ORBIT
from plant_sitl.guided_moves import speed_limited
from plant_sitl.mission_exec import MissionRun, MissionSettings
from plant_sitl.navigator import LAND, LOITER, MISSION, RTL, Navigator
from plant_sitl.orbit import Orbit
from plant_sitl.rotation import yaw_from_quat
from quadlink import px4

OffboardSetpoint = Setpoint | AttitudeSetpoint


class FlightModes:
    """What the vehicle's own loops fly, and what they command."""

    def __init__(self, autopilot: BuiltinAutopilot, navigator: Navigator | None = None) -> None:
        self.autopilot = autopilot
        self.navigator = navigator or Navigator()
        self.offboard_setpoint: OffboardSetpoint | None = None
        """The latest OFFBOARD setpoint for the loops; None when actuator targets drive."""
        self.target_us: int | None = None
        """When the latest setpoint came (µs, vehicle time)."""
        self.raw_rates: AttitudeSetpoint | None = None
        """PX4's second publisher: a SET_ATTITUDE_TARGET with an attitude and rates also
        publishes ``vehicle_rates_setpoint``, which the rate loop flies until the attitude
        loop next publishes its own (``quadlink.px4_release``): one loop step here."""
        self.mission: MissionRun | None = None
        """The mission the mission mode flies (``plant_sitl.mission_exec``)."""
        self.mission_settings = MissionSettings(acceptance_radius_m=10.0, cruise_m_s=5.0)
        """PX4's NAV_ACC_RAD, NAV_MC_ALT_RAD, MPC_XY_CRUISE defaults."""
        self.cruise_speed_m_s: float | None = None
        """PX4's cruising speed (MAV_CMD_DO_CHANGE_SPEED, ``Navigator::set_cruising_speed``;
        None: the loops' limit), which the next reposition takes."""
        self.orbit: Orbit | None = None
        """PX4's orbit while in ORBIT (``plant_sitl.orbit``)."""
        self.loiter_speed_m_s: float | None = None
        """The horizontal speed AUTO.LOITER flies a reposition at (its param1, or the cruising
        speed when it came)."""

    def armed_at(self, p_ned: np.ndarray) -> None:
        """Arming: home is here."""
        self.navigator.set_home(p_ned)

    def engage(
        self,
        mode: tuple[int, int],
        p_ned: np.ndarray,
        q: np.ndarray,
        takeoff_alt_m: float | None = None,
    ) -> None:
        """A new mode: built-in modes start from the estimate (position and heading)."""
        self.autopilot.hold_heading(yaw_from_quat(q))
        if mode[0] == px4.MAIN_OFFBOARD:
            return
        self.autopilot.landing = mode == LAND
        self.loiter_speed_m_s = None
        self.orbit = Orbit.entered(p_ned, yaw_from_quat(q)) if mode == ORBIT else None
        self.navigator.engage(mode, p_ned, takeoff_alt_m)

    guided = False
    """True for ArduCopter's flavour (``plant_sitl.guided.GuidedFlight``), whose GUIDED mode
    flies something (a hold) even without a setpoint."""

    def takes(self, setpoint: OffboardSetpoint) -> bool:
        """Whether this kind of setpoint is flown (PX4's OFFBOARD: every kind)."""
        return True

    def offboard_target(
        self,
        setpoint: OffboardSetpoint | None,
        now_us: int = 0,
        raw_rates: AttitudeSetpoint | None = None,
    ) -> None:
        """The offboard's latest setpoint (None: an actuator target), received at ``now_us``
        (GUIDED's timeouts count from it; PX4's offboard-loss timeout is the commander's), and
        the rate setpoint published beside an attitude one (``raw_rates``, PX4's: flown at the
        next loop step)."""
        self.offboard_setpoint = setpoint
        self.raw_rates = raw_rates
        self.target_us = now_us

    def builtin(
        self, p_ned, v_ned, q, w_body, dt_s: float
    ) -> tuple[float, np.ndarray, tuple[int, int] | None]:
        """``(thrust_n, torque_nm, next_mode)`` of the built-in mode for the estimate;
        ``next_mode`` when the mode is done (take-off reached, home reached), else None."""
        if self.navigator.mode == MISSION and self.mission is not None:
            sp, handover = self.mission.setpoint(p_ned, dt_s)
            next_mode = {"rtl": RTL, "land": LAND}.get(handover)
        else:
            sp, next_mode = self.navigator.setpoint(p_ned)
        if self.orbit is not None:
            sp = self.orbit.setpoint(p_ned)
        elif self.navigator.mode == LOITER:
            sp = speed_limited(sp, p_ned, self.loiter_speed_m_s, self.autopilot.gains.k_p_per_s)
        thrust, torque = self.autopilot.track(sp, p_ned, v_ned, q, w_body, dt_s)
        return thrust, torque, next_mode

    def offboard(self, p_ned, v_ned, q, w_body, dt_s: float) -> tuple[float, np.ndarray] | None:
        """``(thrust_n, torque_nm)`` for the OFFBOARD setpoint, or None when actuator targets
        drive the motors."""
        sp = self.offboard_setpoint
        if sp is None:
            return None
        if self.raw_rates is not None:
            sp, self.raw_rates = self.raw_rates, None
        if isinstance(sp, AttitudeSetpoint):
            return self.autopilot.track_attitude(sp, q, w_body)
        return self.autopilot.track(sp, p_ned, v_ned, q, w_body, dt_s)
