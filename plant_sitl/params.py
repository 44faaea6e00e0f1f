"""The vehicle's parameters: its real settings, under PX4's names where PX4 has one.

Each :class:`Parameter` reads and writes one live setting (the commander's failsafe, the
navigator's take-off and return, the loops' gains and limits), so a PARAM_SET takes effect at
the next tick. ``SIM_*`` are this simulator's own and read-only (the perturbations are fixed
when the vehicle starts). Values travel as PX4 sends them: REAL32 as the float, INT32 as its
four bytes in the float field (MAVLink's byte-wise encoding, which PX4 uses and says in
AUTOPILOT_VERSION). Pure: no MAVLink I/O (``plant_sitl.param_protocol`` answers the messages).
"""

from __future__ import annotations

import dataclasses
import math
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from plant_sitl.ardupilot_streams import SR_GROUPS, set_group_rate
from plant_sitl.fence_failsafe import FENCE_ACTIONS, GF_ACTIONS
from plant_sitl.motors import HOVER_LIMITS, PX4_HOVER_RANGE
from quadlink.mav import mavlink

if TYPE_CHECKING:
    from plant_sitl.server import VehicleServer

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT32 = mavlink.MAV_PARAM_TYPE_INT32
INT16 = mavlink.MAV_PARAM_TYPE_INT16
INT8 = mavlink.MAV_PARAM_TYPE_INT8
_INTEGERS = (INT8, INT16, INT32)


@dataclass(frozen=True)
class Parameter:
    """One parameter: its name (<= 16 characters), type, bounds and live accessors."""

    name: str
    kind: int
    get: Callable[[], float]
    set: Callable[[float], None] | None  # None: read-only
    low: float = -math.inf
    high: float = math.inf
    doc: str = ""
    values: dict[int, str] | None = None  # the only values taken, and what each means

    def check(self, value: float) -> str | None:
        """Why ``value`` cannot be set (None: it can)."""
        if self.set is None:
            return f"{self.name} is read-only"
        if not math.isfinite(value):
            return f"{self.name} must be finite, not {value}"
        if self.kind in _INTEGERS and value != int(value):
            return f"{self.name} is an integer, not {value}"
        if not self.low <= value <= self.high:
            return f"{self.name} must be within [{self.low:g}, {self.high:g}], not {value:g}"
        if self.values is not None and int(value) not in self.values:
            known = ", ".join(f"{c} {what}" for c, what in self.values.items())
            return f"{self.name} {value:g} is not emulated: use {known}"
        return None


def encode(kind: int, value: float, bytewise: bool = True) -> float:
    """The PARAM_VALUE/PARAM_SET float field carrying ``value``: INT32 byte-wise as PX4
    sends it, or (``bytewise`` False) every type as the float of its value, as ArduPilot."""
    if kind == INT32 and bytewise:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return float(value)


def decode(kind: int, field: float, bytewise: bool = True) -> float:
    """The value a PARAM_SET float field carries for a parameter of type ``kind``."""
    if kind == INT32 and bytewise:
        return float(struct.unpack("<i", struct.pack("<f", field))[0])
    return float(field)


def _replace(holder, attr: str, field_name: str) -> Callable[[float], None]:
    """A setter replacing one field of the frozen dataclass ``holder.attr``."""

    def setter(value: float) -> None:
        setattr(holder, attr, dataclasses.replace(getattr(holder, attr), **{field_name: value}))

    return setter


def _mission(flight, field_name: str, scale: float = 1.0):
    """The accessors of one field of the mission's settings (``plant_sitl.mission_exec``) in
    the parameter's unit (value = SI * ``scale``): the stored settings and the mission being
    flown both take a new value."""

    def setter(value: float) -> None:
        _replace(flight, "mission_settings", field_name)(value / scale)
        if flight.mission is not None:
            _replace(flight.mission, "settings", field_name)(value / scale)

    return (lambda: getattr(flight.mission_settings, field_name) * scale), setter


def vehicle_parameters(v: VehicleServer) -> list[Parameter]:
    """The parameters of a running vehicle, in PARAM_VALUE index order."""
    cmd, nav, ap = v.commander, v.flight.navigator, v.flight.autopilot

    def land_speed(value: float) -> None:
        _replace(nav, "settings", "land_speed_m_s")(value)
        _replace(ap, "gains", "descent_rate_m_s")(value)

    obl = cmd.release.offboard_loss_actions  # COM_OBL_ACT (1.13) or COM_OBL_RC_ACT (1.14+)
    g, s = (lambda f: lambda: getattr(ap.gains, f)), (lambda f: lambda: getattr(nav.settings, f))
    return [
        Parameter("COM_OF_LOSS_T", REAL32, lambda: cmd.offboard_timeout_s,
                  lambda x: setattr(cmd, "offboard_timeout_s", x), 0.05, 60.0,
                  "offboard loss timeout, s"),
        Parameter(cmd.release.offboard_loss_param, INT32, lambda: cmd.offboard_loss_code,
                  lambda x: cmd.set_offboard_loss_code(int(x)), min(obl), max(obl),
                  "offboard loss action without RC (replaces a --failsafe override)", obl),
        Parameter("COM_DISARM_LAND", REAL32, lambda: cmd.landed_disarm_s,
                  lambda x: setattr(cmd, "landed_disarm_s", x), 0.0, 20.0,
                  "disarm this long after landing, s"),
        Parameter("MIS_TAKEOFF_ALT", REAL32, s("takeoff_alt_m"),
                  _replace(nav, "settings", "takeoff_alt_m"), 0.5, 100.0,
                  "take-off altitude above the ground, m"),
        Parameter("MPC_TKO_SPEED", REAL32, s("takeoff_speed_m_s"),
                  _replace(nav, "settings", "takeoff_speed_m_s"), 0.1, 5.0, "climb in take-off"),
        Parameter("RTL_RETURN_ALT", REAL32, s("rtl_return_alt_m"),
                  _replace(nav, "settings", "rtl_return_alt_m"), 0.5, 150.0,
                  "return altitude above home, m"),
        Parameter("MPC_LAND_SPEED", REAL32, s("land_speed_m_s"), land_speed, 0.1, 2.0,
                  "descent in AUTO.LAND, m/s"),
        # navigator/navigator_params.c, mc_pos_control: what AUTO.MISSION reads
        Parameter("NAV_ACC_RAD", REAL32, *_mission(v.flight, "acceptance_radius_m"), 0.05, 200.0,
                  "waypoint acceptance radius (an item's param2 first), m"),
        Parameter("NAV_MC_ALT_RAD", REAL32, *_mission(v.flight, "alt_acceptance_m"), 0.05,
                  200.0, "waypoint altitude acceptance, m"),
        Parameter("MPC_XY_CRUISE", REAL32, *_mission(v.flight, "cruise_m_s"), 0.5, 20.0,
                  "mission cruise speed (capped by MPC_XY_VEL_MAX), m/s"),
        Parameter("MPC_XY_VEL_MAX", REAL32, g("v_xy_max_m_s"),
                  _replace(ap, "gains", "v_xy_max_m_s"), 0.1, 20.0, "horizontal speed limit"),
        Parameter("MPC_Z_VEL_MAX_UP", REAL32, g("v_up_max_m_s"),
                  _replace(ap, "gains", "v_up_max_m_s"), 0.1, 8.0, "climb limit, m/s"),
        Parameter("MPC_Z_VEL_MAX_DN", REAL32, g("v_down_max_m_s"),
                  _replace(ap, "gains", "v_down_max_m_s"), 0.1, 4.0, "descent limit, m/s"),
        Parameter("MPC_ACC_HOR", REAL32, g("a_max_m_s2"),
                  _replace(ap, "gains", "a_max_m_s2"), 0.5, 15.0, "acceleration limit"),
        Parameter("MPC_TILTMAX_AIR", REAL32, lambda: math.degrees(ap.gains.tilt_max_rad),
                  lambda x: _replace(ap, "gains", "tilt_max_rad")(math.radians(x)), 5.0, 60.0,
                  "tilt limit, degrees"),
        Parameter("MPC_XY_P", REAL32, g("k_p_per_s"), _replace(ap, "gains", "k_p_per_s"),
                  0.1, 5.0, "position loop gain, 1/s (also the vertical one here)"),
        Parameter("MPC_XY_VEL_P_ACC", REAL32, g("k_v_per_s"), _replace(ap, "gains", "k_v_per_s"),
                  0.1, 10.0, "velocity loop gain, 1/s"),
        Parameter("SIM_ATT_OMEGA", REAL32, g("omega_att_rad_s"),
                  _replace(ap, "gains", "omega_att_rad_s"), 2.0, 40.0,
                  "attitude loop natural frequency, rad/s"),
        Parameter("SIM_ATT_ZETA", REAL32, g("zeta_att"), _replace(ap, "gains", "zeta_att"),
                  0.3, 2.0, "attitude loop damping"),
        # PX4 mc_pos_control/multicopter_position_control_params.c: a setting (0.1-0.8), which
        # only seeds the hover thrust estimator; the vehicle never writes it back
        Parameter("MPC_THR_HOVER", REAL32, lambda: v.hover.value,
                  lambda x: setattr(v.hover, "value", x), *PX4_HOVER_RANGE,
                  "hover thrust / maximum (a setting; the loops here fly the true one)"),
        # PX4 src/lib/mixer_module/motor_params.c; FunctionMotors::updateValues inverts it
        Parameter("THR_MDL_FAC", REAL32, lambda: v.quad.motor_model.thr_mdl_fac,
                  _replace(v.quad, "motor_model", "thr_mdl_fac"), 0.0, 1.0,
                  "thrust model: rel_thrust = f u^2 + (1 - f) u"),
        Parameter("MAV_SYS_ID", INT32, lambda: v.config.system_id, None, doc="system id"),
        *px4_health_parameters(v),
        *px4_fence_parameters(v.geofence),
        *simulation_parameters(v),
    ]  # fmt: skip


def simulation_parameters(v: VehicleServer) -> list[Parameter]:
    """The simulation's own read-only settings (``SIM_*``), in either flavour."""
    p, n = v.quad.perturbations, v.sensors.noise
    return [
        Parameter("SIM_MASS_SCALE", REAL32, lambda: p.mass_scale, None, doc="true/file mass"),
        Parameter("SIM_INERTIA_SCL", REAL32, lambda: p.inertia_scale, None,
                  doc="true/file inertia"),
        Parameter("SIM_SLUNG_KG", REAL32, lambda: p.slung_load_kg, None, doc="slung load, kg"),
        Parameter("SIM_DRAG", INT32, lambda: int(p.drag), None, doc="aerodynamic drag on"),
        Parameter("SIM_MOTOR_CURVE", REAL32, lambda: v.quad.motor_model.true_curve, None,
                  doc="true motors: rel_thrust = K u^2 + (1 - K) u"),
        Parameter("SIM_GPS_NOISE_M", REAL32, lambda: n.position_m, None,
                  doc="position sensor white noise, 1 sigma, m"),
        Parameter("SIM_GYRO_NOISE", REAL32, lambda: n.gyro_rad_s, None,
                  doc="gyro white noise, 1 sigma, rad/s"),
        Parameter("SIM_ACC_NOISE", REAL32, lambda: n.accel_m_s2, None,
                  doc="accelerometer white noise, 1 sigma, m/s^2"),
    ]  # fmt: skip


def arducopter_parameters(v: VehicleServer) -> list[Parameter]:
    """The parameters of ``--autopilot ardupilot``, under ArduCopter's names and units (cm,
    cm/s, centidegrees), in PARAM_VALUE index order."""
    cmd, nav, ap, flight = v.commander, v.flight.navigator, v.flight.autopilot, v.flight
    motors = (lambda f: lambda: getattr(v.quad.motor_model, f)), (
        lambda f: _replace(v.quad, "motor_model", f))  # fmt: skip

    def land_speed(cm_s: float) -> None:
        _replace(nav, "settings", "land_speed_m_s")(cm_s / 100.0)
        _replace(ap, "gains", "descent_rate_m_s")(cm_s / 100.0)

    def guided(f: str, scale: float = 1.0):
        return (lambda: getattr(flight.settings, f) * scale,
                lambda x: _replace(flight, "settings", f)(x / scale))  # fmt: skip

    return [
        Parameter("GUID_OPTIONS", INT32, *guided("options"), 0, 2**16 - 1,
                  "GUIDED options; bit 3 (8): SET_ATTITUDE_TARGET thrust is thrust"),
        Parameter("GUID_TIMEOUT", REAL32, *guided("timeout_s"), 0.1, 5.0,
                  "GUIDED setpoint timeout, s"),
        Parameter("WPNAV_SPEED_UP", REAL32, *guided("speed_up_m_s", 100.0), 10.0, 1000.0,
                  "climb at SET_ATTITUDE_TARGET thrust 1, cm/s"),
        Parameter("WPNAV_SPEED_DN", REAL32, *guided("speed_down_m_s", 100.0), 10.0, 500.0,
                  "descent at SET_ATTITUDE_TARGET thrust 0, cm/s"),
        # AC_WPNav/AC_WPNav.cpp var_info: what AUTO reads (the loops cap the speed)
        Parameter("WPNAV_SPEED", REAL32, *_mission(flight, "cruise_m_s", 100.0), 20.0, 2000.0,
                  "AUTO's horizontal speed, cm/s"),
        Parameter("WPNAV_RADIUS", REAL32, *_mission(flight, "acceptance_radius_m", 100.0), 5.0,
                  1000.0, "waypoint radius, cm"),
        Parameter("WPNAV_ACCEL", REAL32, lambda: ap.gains.a_max_m_s2 * 100.0,
                  lambda x: _replace(ap, "gains", "a_max_m_s2")(x / 100.0), 50.0, 500.0,
                  "horizontal acceleration (the loops' limit), cm/s/s"),
        Parameter("DISARM_DELAY", INT16, lambda: cmd.disarm_delay_s,
                  lambda x: setattr(cmd, "disarm_delay_s", x), 0, 127,
                  "disarm this long on the ground, s (0: never)"),
        Parameter("LAND_SPEED", REAL32, lambda: nav.settings.land_speed_m_s * 100.0, land_speed,
                  30.0, 200.0, "final descent, cm/s"),
        Parameter("RTL_ALT", INT32, lambda: round(nav.settings.rtl_return_alt_m * 100.0),
                  lambda x: _replace(nav, "settings", "rtl_return_alt_m")(x / 100.0), 50, 300000,
                  "return altitude above home, cm"),
        Parameter("ANGLE_MAX", INT16, lambda: round(math.degrees(ap.gains.tilt_max_rad) * 100),
                  lambda x: _replace(ap, "gains", "tilt_max_rad")(math.radians(x / 100.0)),
                  1000, 8000, "tilt limit, centidegrees"),
        # AP_MotorsMulticopter var_info; learned in flight (plant_sitl.motors.HoverThrustLearner)
        Parameter("MOT_THST_HOVER", REAL32, lambda: v.hover.value,
                  lambda x: setattr(v.hover, "value", x), *HOVER_LIMITS,
                  "hover thrust / maximum (learned in flight with MOT_HOVER_LEARN)"),
        Parameter("MOT_HOVER_LEARN", INT8, lambda: v.hover.learn,
                  lambda x: setattr(v.hover, "learn", int(x)), 0, 2,
                  "hover thrust learning: 0 off, 1 learn, 2 learn and save"),
        # AP_Motors_Thrust_Linearization: thrust_to_actuator
        Parameter("MOT_THST_EXPO", REAL32, motors[0]("thst_expo"), motors[1]("thst_expo"),
                  -1.0, 1.0, "thrust curve expo: 0 linear, 1 second order"),
        Parameter("MOT_SPIN_MIN", REAL32, motors[0]("spin_min"), motors[1]("spin_min"),
                  0.0, 0.3, "actuator at zero thrust (armed, flying)"),
        Parameter("MOT_SPIN_MAX", REAL32, motors[0]("spin_max"), motors[1]("spin_max"),
                  0.9, 1.0, "actuator at full thrust"),
        # AC_AttitudeControl_Multi::get_throttle_boosted, in GUIDED thrust as thrust
        Parameter("ATC_ANGLE_BOOST", INT8, *guided("angle_boost"), 0, 1,
                  "angle boost: thrust / cos(tilt) (GUIDED, GUID_OPTIONS bit 3)"),
        Parameter("SYSID_THISMAV", INT16, lambda: v.config.system_id, None, doc="system id"),
        *arducopter_health_parameters(v),
        *stream_rate_parameters(v),
        *ardupilot_fence_parameters(v.geofence),
        *simulation_parameters(v),
    ]  # fmt: skip


def px4_health_parameters(v: VehicleServer) -> list[Parameter]:
    """PX4's battery and arming-check parameters the pre-arm checks read
    (``plant_sitl.prearm``; ``src/lib/battery/battery_params_*.c``, ``commander_params.c``)."""
    checks, battery = v.checks, v.battery
    px4 = (lambda f: lambda: getattr(checks.px4, f)), (lambda f: _replace(checks, "px4", f))
    return [
        Parameter("BAT_LOW_THR", REAL32, px4[0]("bat_low_thr"), px4[1]("bat_low_thr"), 0.12,
                  0.5, "low battery warning below this charge, 0-1"),
        Parameter("BAT_CRIT_THR", REAL32, px4[0]("bat_crit_thr"), px4[1]("bat_crit_thr"), 0.05,
                  0.5, "critical battery (arming refused) below this charge, 0-1"),
        Parameter("BAT_EMERGEN_THR", REAL32, px4[0]("bat_emergen_thr"),
                  px4[1]("bat_emergen_thr"), 0.03, 0.5, "emergency battery below this charge"),
        Parameter("COM_ARM_WO_GPS", INT32, px4[0]("com_arm_wo_gps"), px4[1]("com_arm_wo_gps"),
                  0, 2, "arming without a GPS fix", {0: "deny", 1: "warn", 2: "allow"}),
        Parameter("BAT1_CAPACITY", REAL32, lambda: battery.capacity_mah,
                  lambda x: setattr(battery, "capacity_mah", x), 100.0, 100000.0,
                  "battery capacity, mAh"),
        Parameter("BAT1_N_CELLS", INT32, lambda: battery.cells, None, doc="cells in series"),
    ]  # fmt: skip


def arducopter_health_parameters(v: VehicleServer) -> list[Parameter]:
    """ArduCopter's arming, battery and frame parameters (``AP_Arming.cpp``,
    ``AP_BattMonitor_Params.cpp``, ``AP_MotorsMulticopter``): the checks read them
    (``plant_sitl.prearm``); the frame is a fact of the vehicle file, read-only."""
    checks, battery = v.checks, v.battery
    batt = (
        (lambda f: lambda: getattr(checks.battery, f)),
        (lambda f: _replace(checks, "battery", f)),
    )

    def threshold(name: str, field_name: str, high: float, what: str) -> Parameter:
        return Parameter(name, REAL32, batt[0](field_name), batt[1](field_name), 0.0, high, what)

    return [
        Parameter("ARMING_CHECK", INT32, lambda: checks.arming_check,
                  lambda x: setattr(checks, "arming_check", int(x)), 0, 2**20 - 1,
                  "pre-arm checks: bit 0 all, bit 8 battery (0: none)"),
        Parameter("BATT_MONITOR", INT8, lambda: 4, None, doc="analog voltage and current"),
        Parameter("BATT_CAPACITY", INT32, lambda: round(battery.capacity_mah),
                  lambda x: setattr(battery, "capacity_mah", float(x)), 100, 100000,
                  "battery capacity, mAh"),
        threshold("BATT_ARM_VOLT", "arm_volt", 100.0, "arm only above, V (0: off)"),
        threshold("BATT_ARM_MAH", "arm_mah", 100000.0, "arm only with this left, mAh (0: off)"),
        threshold("BATT_LOW_VOLT", "low_volt", 100.0, "low battery below, V (0: off)"),
        threshold("BATT_LOW_MAH", "low_mah", 100000.0, "low battery below, mAh left (0: off)"),
        threshold("BATT_CRT_VOLT", "crt_volt", 100.0, "critical battery below, V (0: off)"),
        threshold("BATT_CRT_MAH", "crt_mah", 100000.0, "critical below, mAh left (0: off)"),
        Parameter("FRAME_CLASS", INT8, lambda: 1, None, doc="1: quad"),
        Parameter("FRAME_TYPE", INT8, lambda: 1, None, doc="1: X"),
    ]  # fmt: skip


def stream_rate_parameters(v: VehicleServer) -> list[Parameter]:
    """ArduPilot's ``SRn_`` stream rates, one set per link n (``SR_GROUPS``), live: reading
    one gives the group's rate on that link, writing one sets it (as REQUEST_DATA_STREAM)."""
    out = []
    for n, link in enumerate(v.links):
        for suffix, group in SR_GROUPS.items():
            out.append(Parameter(
                f"SR{n}_{suffix}", INT16,
                lambda link=link, group=group: round(link.group_rates_hz.get(group, 0.0)),
                lambda x, link=link, group=group: set_group_rate(link, group, x),
                0, 400, f"link {n} stream group rate, Hz",
            ))  # fmt: skip
    return out


def px4_fence_parameters(fence) -> list[Parameter]:
    """PX4's geofence parameters (``src/modules/navigator/geofence_params.c``), live on
    ``fence`` (``plant_sitl.fence_failsafe.Px4Geofence``)."""
    return [
        Parameter("GF_ACTION", INT32, lambda: fence.settings.action,
                  lambda x: _replace(fence, "settings", "action")(int(x)), 0, 5,
                  "geofence breach action", dict(GF_ACTIONS)),
        Parameter("GF_MAX_HOR_DIST", REAL32, lambda: fence.settings.max_hor_dist_m,
                  _replace(fence, "settings", "max_hor_dist_m"), 0.0, 10000.0,
                  "maximum horizontal distance from home, m (0: off)"),
        Parameter("GF_MAX_VER_DIST", REAL32, lambda: fence.settings.max_ver_dist_m,
                  _replace(fence, "settings", "max_ver_dist_m"), 0.0, 10000.0,
                  "maximum altitude above home, m (0: off)"),
    ]  # fmt: skip


def ardupilot_fence_parameters(fence) -> list[Parameter]:
    """ArduCopter's fence parameters (``AC_Fence::var_info``, metres), live on ``fence``
    (``plant_sitl.fence_failsafe.ArduCopterFence``). The documented ranges (FENCE_RADIUS 30 to
    10000, FENCE_ALT_MAX 10 to 1000) are advice ArduPilot does not enforce; the pre-arm check
    refuses what cannot work (``ArduCopterFence.arm_refusal``)."""
    s = lambda f: lambda: getattr(fence.settings, f)  # noqa: E731
    return [
        Parameter("FENCE_ENABLE", INT8, s("enable"), lambda x: fence.set_enabled(bool(x)), 0, 1,
                  "fence on"),
        Parameter("FENCE_TYPE", INT8, s("type_mask"),
                  lambda x: _replace(fence, "settings", "type_mask")(int(x)), 0, 15,
                  "fences: 1 max altitude, 2 circle, 4 uploaded zones, 8 min altitude"),
        Parameter("FENCE_ACTION", INT8, s("action"),
                  lambda x: _replace(fence, "settings", "action")(int(x)), 0, 5,
                  "breach action", dict(FENCE_ACTIONS)),
        Parameter("FENCE_ALT_MAX", REAL32, s("alt_max_m"),
                  _replace(fence, "settings", "alt_max_m"), -100.0, 10000.0,
                  "maximum altitude above home, m"),
        Parameter("FENCE_ALT_MIN", REAL32, s("alt_min_m"),
                  _replace(fence, "settings", "alt_min_m"), -1000.0, 1000.0,
                  "minimum altitude above home, m"),
        Parameter("FENCE_RADIUS", REAL32, s("radius_m"), _replace(fence, "settings", "radius_m"),
                  -1.0, 100000.0, "circle about home, m"),
        Parameter("FENCE_MARGIN", REAL32, s("margin_m"), _replace(fence, "settings", "margin_m"),
                  -1.0, 100.0, "margin kept from the fence, m"),
    ]  # fmt: skip
