"""The pre-arm checks (``plant_sitl.prearm``) and the SYS_STATUS bits and EKF flags
(``plant_sitl.health``) as each firmware sets them, against pymavlink's constants."""

from __future__ import annotations

import pytest

from plant_sitl import health, prearm
from plant_sitl.battery import Battery
from quadlink.mav import mavlink as m

FIX, NO_FIX = m.GPS_FIX_TYPE_3D_FIX, m.GPS_FIX_TYPE_NO_FIX
GUIDED, STABILIZE = 4, 0


def view(remaining: float = 1.0, fix: int = FIX) -> prearm.HealthView:
    b = Battery.charged(remaining)
    return prearm.HealthView(b.remaining, b.voltage_v, b.used_mah, b.capacity_mah, fix)


def test_px4_passes_with_a_fix_and_a_charge():
    assert prearm.px4_failures(view(), prearm.Px4Settings()) == ()


@pytest.mark.parametrize(
    ("remaining", "level", "blocks"),
    [
        (0.10, m.MAV_BATTERY_CHARGE_STATE_LOW, False),
        (0.06, m.MAV_BATTERY_CHARGE_STATE_CRITICAL, True),
        (0.04, m.MAV_BATTERY_CHARGE_STATE_EMERGENCY, True),
    ],
)
def test_px4_battery_warns_when_low_and_refuses_when_critical(remaining, level, blocks):
    s = prearm.Px4Settings()
    assert prearm.px4_battery_warning(remaining, s) == level
    (failure,) = prearm.px4_failures(view(remaining), s)
    assert (failure.component, failure.text, failure.blocks) == (
        "battery", "Low battery level", blocks)  # fmt: skip
    assert failure.severity == m.MAV_SEVERITY_EMERGENCY


@pytest.mark.parametrize(
    ("com_arm_wo_gps", "said", "severity"),
    [
        (0, "Preflight Fail: GPS fix too low", m.MAV_SEVERITY_CRITICAL),
        (1, "Preflight: GPS fix too low", m.MAV_SEVERITY_WARNING),
        (2, None, None),
    ],
)
def test_px4_without_a_fix_says_what_com_arm_wo_gps_says_and_has_no_position(
    com_arm_wo_gps, said, severity
):
    failures = prearm.px4_failures(
        view(fix=NO_FIX), prearm.Px4Settings(com_arm_wo_gps=com_arm_wo_gps)
    )
    assert prearm.blocking(failures), "no global position: every flown mode is refused"
    texts = [(f.text, f.severity) for f in failures if f.text]
    assert texts == ([(said, severity)] if said else [])


def test_px4_arm_texts_end_with_the_commanders_refusal():
    checks = prearm.ArmingChecks(NO_FIX, ardupilot=False)
    failures = checks.failures(view(fix=NO_FIX), 0)
    texts = [t for _, t in checks.arm_texts(failures)]
    assert texts == ["Preflight: GPS fix too low", prearm.PX4_ARM_DENIED_TEXT]
    assert checks.periodic_texts(failures, 0, False) == ()


def test_arducopter_needs_a_position_in_gps_modes_only():
    s = prearm.ArduBatterySettings()
    (failure,) = prearm.arducopter_failures(view(fix=NO_FIX), s, 1, GUIDED)
    assert failure.text == "Need Position Estimate" and failure.blocks
    assert prearm.arducopter_failures(view(fix=NO_FIX), s, 1, STABILIZE) == ()
    # a mandatory check: ARMING_CHECK 0 does not skip it
    assert prearm.arducopter_failures(view(fix=NO_FIX), s, 0, GUIDED)


@pytest.mark.parametrize(
    ("settings", "why"),
    [
        (prearm.ArduBatterySettings(arm_volt=12.0), "below minimum arming voltage"),
        (prearm.ArduBatterySettings(arm_mah=300), "below minimum arming capacity"),
        (prearm.ArduBatterySettings(low_volt=11.5), "low voltage failsafe"),
        (prearm.ArduBatterySettings(low_mah=300), "low capacity failsafe"),
        (prearm.ArduBatterySettings(crt_volt=11.0, low_volt=0), "critical voltage failsafe"),
        (prearm.ArduBatterySettings(crt_mah=250), "critical capacity failsafe"),
    ],
)
def test_arducopter_battery_says_its_first_failing_reason(settings, why):
    v = view(0.2)  # 200 mAh left, 3 x 3.64 V
    (failure,) = prearm.arducopter_failures(v, settings, 1, GUIDED)
    assert failure.text == f"Battery 1 {why}"
    assert prearm.arducopter_failures(v, settings, prearm.ARMING_CHECK_BATTERY, GUIDED)
    assert prearm.arducopter_failures(v, settings, 2, GUIDED) == (), "battery check off"


def test_arducopter_defaults_pass_a_full_battery():
    assert prearm.arducopter_failures(view(), prearm.ArduBatterySettings(), 1, GUIDED) == ()


def test_arducopter_repeats_prearm_texts_every_30_s_while_disarmed():
    checks = prearm.ArmingChecks(NO_FIX, ardupilot=True)
    failures = checks.failures(view(fix=NO_FIX), GUIDED)
    assert checks.periodic_texts(failures, 0, False) == ("PreArm: Need Position Estimate",)
    assert checks.periodic_texts(failures, 29_000_000, False) == ()
    assert checks.periodic_texts(failures, 30_000_000, False) == ("PreArm: Need Position Estimate",)
    assert checks.periodic_texts(failures, 31_000_000, True) == (), "armed: nothing"
    assert [t for _, t in checks.arm_texts(failures)] == ["Arm: Need Position Estimate"]


def test_px4_sys_status_bits_with_a_fix():
    present, enabled, healthy = health.px4_sys_status((), gps_fused=True)
    for bit in (m.MAV_SYS_STATUS_SENSOR_GPS, m.MAV_SYS_STATUS_SENSOR_3D_GYRO,
                m.MAV_SYS_STATUS_SENSOR_3D_ACCEL, m.MAV_SYS_STATUS_AHRS,
                m.MAV_SYS_STATUS_SENSOR_BATTERY):  # fmt: skip
        assert present & bit and enabled & bit and healthy & bit, hex(bit)
    assert healthy & m.MAV_SYS_STATUS_PREARM_CHECK
    assert not present & m.MAV_SYS_STATUS_PREARM_CHECK, "PX4: a health bit only"
    assert not present & m.MAV_SYS_STATUS_SENSOR_VISION_POSITION, "PX4 fills no vision bit"
    assert not (present | enabled | healthy) & m.MAV_SYS_STATUS_GEOFENCE, "nor a geofence one"
    # absent and silent: healthy, not enabled (fillOutComponent)
    assert healthy & m.MAV_SYS_STATUS_SENSOR_3D_MAG and not enabled & m.MAV_SYS_STATUS_SENSOR_3D_MAG


def test_px4_sys_status_bits_without_a_fix_and_with_a_critical_battery():
    s = prearm.Px4Settings()
    failures = prearm.px4_failures(view(0.06, NO_FIX), s)
    present, enabled, healthy = health.px4_sys_status(failures, gps_fused=False)
    gps, bat = m.MAV_SYS_STATUS_SENSOR_GPS, m.MAV_SYS_STATUS_SENSOR_BATTERY
    assert not present & gps and enabled & gps and not healthy & gps, "required but missing"
    assert present & bat and enabled & bat and not healthy & bat
    assert not healthy & m.MAV_SYS_STATUS_PREARM_CHECK


def test_arducopter_sys_status_bits():
    present, enabled, healthy = health.arducopter_sys_status((), True, False, 1)
    prearm_bit = m.MAV_SYS_STATUS_PREARM_CHECK
    assert present & prearm_bit and enabled & prearm_bit and healthy & prearm_bit
    assert healthy & m.MAV_SYS_STATUS_SENSOR_GPS
    assert healthy & m.MAV_SYS_STATUS_GEOFENCE and not present & m.MAV_SYS_STATUS_GEOFENCE
    failures = prearm.arducopter_failures(view(fix=NO_FIX), prearm.ArduBatterySettings(), 1, 4)
    present, enabled, healthy = health.arducopter_sys_status(failures, False, False, 1)
    assert present & m.MAV_SYS_STATUS_SENSOR_GPS and not healthy & m.MAV_SYS_STATUS_SENSOR_GPS
    assert not healthy & prearm_bit
    assert health.arducopter_sys_status(failures, False, True, 1)[2] & prearm_bit, "armed"
    present, enabled, healthy = health.arducopter_sys_status((), True, False, 0)
    assert present & prearm_bit and not enabled & prearm_bit, "ARMING_CHECK 0: not enabled"


def test_ekf_flags_are_ardupilots_ready_value_and_dronekits_test():
    assert health.ekf_flags(True) == 831
    assert health.ekf_flags(True) & m.EKF_PRED_POS_HORIZ_ABS
    no_fix = health.ekf_flags(False)
    assert not no_fix & (m.EKF_PRED_POS_HORIZ_ABS | m.EKF_POS_HORIZ_ABS)
    assert no_fix & m.EKF_CONST_POS_MODE


def test_battery_starts_at_the_charge_given_and_stops_there_below_10_percent():
    b = Battery.charged(0.05)
    assert b.remaining == pytest.approx(0.05)
    b.update(1.0, 1.0)
    assert b.remaining == pytest.approx(0.05), "the floor is where it started"
    b = Battery.charged(0.5)
    b.update(1.0, 1.0)
    assert 0.49 < b.remaining < 0.5
    with pytest.raises(ValueError, match="battery-charge"):
        Battery.charged(1.5)


def test_arducopter_runs_its_checks_once_a_second():
    checks = prearm.ArmingChecks(FIX, ardupilot=True)
    assert checks.update_due(0)
    assert not checks.update_due(999_999)
    assert checks.update_due(1_000_000)


def test_statustext_chunks_as_mavlink_2_has_them():
    from plant_sitl.streams import statustext_chunks

    assert statustext_chunks("Arming denied") == [b"Arming denied"]
    long = statustext_chunks(prearm.PX4_ARM_DENIED_TEXT)
    assert b"".join(long).decode() == prearm.PX4_ARM_DENIED_TEXT and len(long[0]) == 50
    assert [len(c) for c in statustext_chunks("x" * 100)] == [50, 50, 0], "an empty last"


def test_arducopter_sys_status_carries_the_fence_bits():
    """The fence's own (present, enabled, healthy) go to MAV_SYS_STATUS_GEOFENCE: a breach
    clears the health bit, which MAVProxy's fence module reads as "fence breach"."""
    bit = m.MAV_SYS_STATUS_GEOFENCE
    present, enabled, healthy = health.arducopter_sys_status((), True, True, 1, (True, True, True))
    assert present & bit and enabled & bit and healthy & bit
    present, enabled, healthy = health.arducopter_sys_status((), True, True, 1, (True, True, False))
    assert present & bit and enabled & bit and not healthy & bit
    assert not health.arducopter_sys_status((), True, True, 1, (True, False, True))[1] & bit
