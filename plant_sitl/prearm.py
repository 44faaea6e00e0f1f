"""Pre-arm checks as PX4 and ArduCopter run them, for the checks this vehicle can fail (pure).

Two things can fail here: the battery (its charge: ``plant-sitl --battery-charge``) and the GPS
fix (``plant-sitl --gps-fix none``: a receiver that has no fix). Everything else a firmware
checks (calibrations, RC, logging, ...) passes on this simulated vehicle, as on a SITL.
:func:`px4_failures` and :func:`arducopter_failures` take a read-only :class:`HealthView` and
the firmware's settings and return the :class:`Failure` list; the commanders refuse arming
when one of them ``blocks``, ``plant_sitl.health`` turns them into SYS_STATUS bits.

PX4 (``src/modules/commander/HealthAndArmingChecks/checks/``, 1.14 and later):

* ``batteryCheck.cpp``, ``BatteryChecks::checkAndReport``: the worst battery's warning level
  (from its charge and ``BAT_LOW_THR`` 0.15, ``BAT_CRIT_THR`` 0.07, ``BAT_EMERGEN_THR`` 0.05,
  ``battery_status.warning``) fails the battery component: LOW only warns (no mode is
  refused), CRITICAL and worse refuse arming in every mode; both say "Low battery level"
  (emergency severity).
* ``estimatorCheck.cpp``, ``EstimatorChecks::checkGps``: with no 3-D fix the EKF's
  ``GPS_CHECK_FAIL_GPS_FIX`` fails the gps component, "Preflight Fail: GPS fix too low"
  (critical, arming refused) with ``COM_ARM_WO_GPS`` 0, "Preflight: GPS fix too low"
  (warning) with 1, its default; nothing with 2. Without GPS the EKF has no global position,
  and ``modeCheck.cpp`` (``ModeChecks::checkAndReport``, "No valid global position estimate",
  an event with no STATUSTEXT) refuses every mode that needs one: all the modes this vehicle
  flies (AUTO.* and OFFBOARD, whose local position is the GPS's here).
* ``Commander::arm`` then refuses with "Arming denied: Resolve system health failures first".

ArduCopter (``libraries/AP_Arming/AP_Arming.cpp``, ``ArduCopter/AP_Arming_Copter.cpp``):

* a failed check says "PreArm: <why>" every ``PREARM_DISPLAY_PERIOD`` (30 s) while disarmed
  (``AP_Arming::update``) and "Arm: <why>" when an arm request fails (``AP_Arming::arm`` sets
  ``running_arming_checks``; ``AP_Arming::check_failed``), critical severity;
* the battery (``ARMING_CHECK`` bit 8 or bit 0, ``AP_Arming::battery_checks`` →
  ``AP_BattMonitor_Backend::arming_checks``): the first of "below minimum arming voltage"
  (``BATT_ARM_VOLT``), "below minimum arming capacity" (``BATT_ARM_MAH``), "low voltage
  failsafe" (``BATT_LOW_VOLT``), "low capacity failsafe" (``BATT_LOW_MAH``), "critical voltage
  failsafe" (``BATT_CRT_VOLT``), "critical capacity failsafe" (``BATT_CRT_MAH``), as "Battery 1
  <why>"; a threshold of 0 is off;
* the position (``AP_Arming_Copter::mandatory_gps_checks``, run even with ``ARMING_CHECK`` 0):
  in a mode that needs GPS (GUIDED, LOITER, POSHOLD, RTL, AUTO, BRAKE) without a position
  estimate, "Need Position Estimate".
"""

from __future__ import annotations

from dataclasses import dataclass, field

from quadlink.mav import mavlink

GPS_FIXES: dict[str, int] = {
    "3d": mavlink.GPS_FIX_TYPE_3D_FIX,
    "none": mavlink.GPS_FIX_TYPE_NO_FIX,
}
"""``plant-sitl --gps-fix`` choices: a 3-D fix (default) or a receiver without a fix."""

SATELLITES_WITH_FIX = 14
"""Satellites a 3-D fix is reported with in GPS_RAW_INT (none without a fix)."""

PX4_BATTERY_LOW_THR = 0.15
PX4_BATTERY_CRIT_THR = 0.07
PX4_BATTERY_EMERGEN_THR = 0.05
"""PX4's ``BAT_LOW_THR``, ``BAT_CRIT_THR``, ``BAT_EMERGEN_THR`` defaults
(``src/lib/battery/battery_params_common.c``)."""

PX4_ARM_DENIED_TEXT = "Arming denied: Resolve system health failures first"
"""``Commander::arm``'s refusal when a health or arming check fails (PX4 1.14 and later)."""

ARMING_CHECK_ALL = 1 << 0
ARMING_CHECK_BATTERY = 1 << 8
"""``AP_Arming::Check`` bits of ``ARMING_CHECK`` (``AP_Arming.h``); 1 (all) is the default."""

ARDUCOPTER_GPS_MODES = frozenset({3, 4, 5, 6, 16, 17})
"""ArduCopter modes whose ``requires_GPS()`` is true among AUTO 3, GUIDED 4, LOITER 5, RTL 6,
POSHOLD 16, BRAKE 17 (``ArduCopter/mode.h``)."""

PREARM_DISPLAY_PERIOD_S = 30.0
"""``AP_Arming``'s ``PREARM_DISPLAY_PERIOD``: how often a failing pre-arm check is repeated."""


@dataclass(frozen=True)
class HealthView:
    """What the checks read of the vehicle (a snapshot).

    Parameters
    ----------
    remaining : float
        Battery charge left, 0-1.
    voltage_v : float
        Battery voltage, V.
    used_mah, capacity_mah : float
        Charge drawn and pack capacity, mAh.
    gps_fix_type : int
        MAVLink ``GPS_FIX_TYPE`` of the receiver.
    """

    remaining: float
    voltage_v: float
    used_mah: float
    capacity_mah: float
    gps_fix_type: int

    @classmethod
    def of(cls, battery, gps_fix_type: int) -> HealthView:
        """The view of a ``plant_sitl.battery.Battery`` (read, not kept) and the fix."""
        return cls(battery.remaining, battery.voltage_v, battery.used_mah,
                   battery.capacity_mah, gps_fix_type)  # fmt: skip

    @property
    def gps_fix_ok(self) -> bool:
        """A 3-D fix or better: what PX4's EKF and ArduPilot's GPS health need."""
        return self.gps_fix_type >= mavlink.GPS_FIX_TYPE_3D_FIX


@dataclass(frozen=True)
class Failure:
    """One failed check.

    Parameters
    ----------
    component : str
        What failed: "battery" or "gps" (a sensor's health bit), "position" (the estimate).
    text : str or None
        The firmware's words (ArduPilot's without the "PreArm: "/"Arm: " prefix); None: the
        firmware says nothing (a PX4 event only).
    blocks : bool
        Arming is refused (False: a warning only).
    severity : int
        MAV_SEVERITY of the STATUSTEXT.
    """

    component: str
    text: str | None
    blocks: bool
    severity: int = mavlink.MAV_SEVERITY_CRITICAL


@dataclass(frozen=True)
class Px4Settings:
    """PX4's parameters the checks read (defaults as PX4's)."""

    bat_low_thr: float = PX4_BATTERY_LOW_THR
    bat_crit_thr: float = PX4_BATTERY_CRIT_THR
    bat_emergen_thr: float = PX4_BATTERY_EMERGEN_THR
    com_arm_wo_gps: int = 1


@dataclass(frozen=True)
class ArduBatterySettings:
    """ArduPilot's ``BATT_*`` thresholds the arming check reads (0: off; ArduCopter's
    defaults: ``BATT_LOW_VOLT`` 10.5 V, the rest 0, ``AP_BattMonitor_Params.cpp``)."""

    arm_volt: float = 0.0
    arm_mah: float = 0.0
    low_volt: float = 10.5
    low_mah: float = 0.0
    crt_volt: float = 0.0
    crt_mah: float = 0.0


def px4_battery_warning(remaining: float, s: Px4Settings) -> int:
    """The MAV_BATTERY_CHARGE_STATE PX4 gives a charge (``Battery::determineWarning``): OK,
    LOW, CRITICAL or EMERGENCY below each threshold."""
    if remaining < s.bat_emergen_thr:
        return mavlink.MAV_BATTERY_CHARGE_STATE_EMERGENCY
    if remaining < s.bat_crit_thr:
        return mavlink.MAV_BATTERY_CHARGE_STATE_CRITICAL
    if remaining < s.bat_low_thr:
        return mavlink.MAV_BATTERY_CHARGE_STATE_LOW
    return mavlink.MAV_BATTERY_CHARGE_STATE_OK


def px4_failures(view: HealthView, s: Px4Settings) -> tuple[Failure, ...]:
    """PX4's failing checks for ``view`` (module docstring), in the order PX4 reports them.

    Parameters
    ----------
    view : HealthView
        The vehicle's battery and GPS.
    s : Px4Settings
        The thresholds and ``COM_ARM_WO_GPS``.

    Returns
    -------
    tuple of Failure
        Empty when every check passes.
    """
    out: list[Failure] = []
    warning = px4_battery_warning(view.remaining, s)
    if warning != mavlink.MAV_BATTERY_CHARGE_STATE_OK:
        critical = warning >= mavlink.MAV_BATTERY_CHARGE_STATE_CRITICAL
        out.append(Failure("battery", "Low battery level", critical,
                           mavlink.MAV_SEVERITY_EMERGENCY))  # fmt: skip
    if not view.gps_fix_ok:
        if s.com_arm_wo_gps == 0:
            out.append(Failure("gps", "Preflight Fail: GPS fix too low", True))
        elif s.com_arm_wo_gps == 1:
            out.append(Failure("gps", "Preflight: GPS fix too low", False,
                               mavlink.MAV_SEVERITY_WARNING))  # fmt: skip
        out.append(Failure("position", None, True))
    return tuple(out)


def ardu_battery_failure(view: HealthView, s: ArduBatterySettings) -> str | None:
    """``AP_BattMonitor_Backend::arming_checks``'s first failing reason, as "Battery 1 ..."
    (None: the battery passes)."""
    left_mah = view.capacity_mah - view.used_mah
    checks = (
        (s.arm_volt > 0 and view.voltage_v < s.arm_volt, "below minimum arming voltage"),
        (s.arm_mah > 0 and left_mah < s.arm_mah, "below minimum arming capacity"),
        (s.low_volt > 0 and view.voltage_v < s.low_volt, "low voltage failsafe"),
        (s.low_mah > 0 and left_mah < s.low_mah, "low capacity failsafe"),
        (s.crt_volt > 0 and view.voltage_v < s.crt_volt, "critical voltage failsafe"),
        (s.crt_mah > 0 and left_mah < s.crt_mah, "critical capacity failsafe"),
    )
    for failed, why in checks:
        if failed:
            return f"Battery 1 {why}"
    return None


def arducopter_failures(
    view: HealthView, s: ArduBatterySettings, arming_check: int, mode: int
) -> tuple[Failure, ...]:
    """ArduCopter's failing pre-arm checks for ``view`` in ``mode`` (module docstring).

    Parameters
    ----------
    view : HealthView
        The vehicle's battery and GPS.
    s : ArduBatterySettings
        The ``BATT_*`` thresholds.
    arming_check : int
        ``ARMING_CHECK``: the battery is checked with bit 0 (all) or bit 8 set.
    mode : int
        The ArduCopter mode number armed in (the position check is for GPS modes).

    Returns
    -------
    tuple of Failure
        Texts without the "PreArm: "/"Arm: " prefix; empty when every check passes.
    """
    out: list[Failure] = []
    if arming_check & (ARMING_CHECK_ALL | ARMING_CHECK_BATTERY):
        battery = ardu_battery_failure(view, s)
        if battery is not None:
            out.append(Failure("battery", battery, True))
    if mode in ARDUCOPTER_GPS_MODES and not view.gps_fix_ok:
        out.append(Failure("position", "Need Position Estimate", True))
    return tuple(out)


def blocking(failures: tuple[Failure, ...]) -> bool:
    """Whether any failure refuses arming."""
    return any(f.blocks for f in failures)


@dataclass
class ArmingChecks:
    """The vehicle's check settings (its parameters write them) and ArduPilot's repeat timer.

    Parameters
    ----------
    gps_fix_type : int
        The receiver's MAVLink ``GPS_FIX_TYPE`` (``--gps-fix``).
    ardupilot : bool
        Run ArduCopter's checks (else PX4's).
    """

    gps_fix_type: int
    ardupilot: bool
    px4: Px4Settings = Px4Settings()
    battery: ArduBatterySettings = ArduBatterySettings()
    arming_check: int = ARMING_CHECK_ALL
    _last_display_us: int | None = field(default=None, init=False, repr=False)
    _next_update_us: int = field(default=0, init=False, repr=False)

    def update_due(self, now_us: int) -> bool:
        """ArduCopter runs ``AP_Arming::update`` at 1 Hz (its scheduler table): True once a
        simulated second."""
        if now_us < self._next_update_us:
            return False
        self._next_update_us = now_us + 1_000_000
        return True

    def failures(self, view: HealthView, mode: int) -> tuple[Failure, ...]:
        """The failing checks of the firmware emulated (``mode``: ArduCopter's number, not
        used for PX4, all of whose flown modes need a position)."""
        if self.ardupilot:
            return arducopter_failures(view, self.battery, self.arming_check, mode)
        return px4_failures(view, self.px4)

    def arm_texts(self, failures: tuple[Failure, ...]) -> tuple[tuple[int, str], ...]:
        """(severity, text) of the STATUSTEXTs a refused arm request gets: PX4's checks' own
        texts then ``PX4_ARM_DENIED_TEXT``; ArduCopter's "Arm: <why>" for each failure."""
        if self.ardupilot:
            return tuple((f.severity, f"Arm: {f.text}") for f in failures if f.text)
        said = tuple((f.severity, f.text) for f in failures if f.text)
        return (*said, (mavlink.MAV_SEVERITY_CRITICAL, PX4_ARM_DENIED_TEXT))

    def periodic_texts(
        self, failures: tuple[Failure, ...], now_us: int, armed: bool
    ) -> tuple[str, ...]:
        """ArduCopter's "PreArm: <why>" texts due now: while disarmed and failing, at once and
        then every ``PREARM_DISPLAY_PERIOD_S`` (``AP_Arming::update``); PX4 repeats none."""
        if not self.ardupilot or armed or not blocking(failures):
            self._last_display_us = None
            return ()
        period_us = round(PREARM_DISPLAY_PERIOD_S * 1e6)
        if self._last_display_us is not None and now_us - self._last_display_us < period_us:
            return ()
        self._last_display_us = now_us
        return tuple(f"PreArm: {f.text}" for f in failures if f.text)
