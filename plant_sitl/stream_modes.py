"""Which messages a link streams from the start, and how the firmware answers a request to
change them: PX4's link modes and ArduPilot's silence, as plant-sitl emulates them.

Pure: tables and functions of the firmware's rules; ``plant_sitl.commands`` and
``plant_sitl.server`` apply them to the links.

PX4 (``src/modules/mavlink/mavlink_main.cpp``, ``Mavlink::configure_streams_to_default``): a
link streams its mode's table (``quadlink.px4_release.default_stream_rates``), HEARTBEAT at
1 Hz in every mode (``Mavlink::task_main``). PX4 SITL starts its links in
``ROMFS/px4fmu_common/init.d-posix/px4-rc.mavlink``: the API/offboard link (binds 14580+i,
pushes to 14540+i) with ``-m onboard``, the ground-station link (binds 18570+i, pushes to
14550) in NORMAL mode followed by ``mavlink stream -r 50 -s`` for LOCAL_POSITION_NED,
GLOBAL_POSITION_INT, ATTITUDE, ATTITUDE_QUATERNION (and messages the plant does not send).
plant-sitl names those three link modes ``onboard``, ``normal`` and ``gcs`` (NORMAL with the
SITL script's overrides); a ``--mavlink`` URL says its mode with a ``#mode=NAME`` suffix and is
``onboard`` without one (a link given by hand is most often for an offboard computer or an
API such as MAVSDK, which PX4 SITL serves with its onboard link).

ArduPilot (``libraries/GCS_MAVLink/GCS_MAVLink_Parameters.cpp``, the Copter ``default_rates``
all 0): a new link streams nothing but HEARTBEAT until asked (``plant_sitl.ardupilot_streams``).

HIGHRES_IMU goes out only on a new IMU sample in PX4 (``streams/HIGHRES_IMU.hpp``,
``MavlinkStreamHighresIMU::send``: it sends when a ``vehicle_imu`` update came), and
``vehicle_imu`` publishes at ``IMU_INTEG_RATE`` (default 200 Hz,
``src/modules/sensors/vehicle_imu/imu_parameters.c``). A faster request is ACCEPTED and
delivers 200 Hz: plant-sitl as PX4 does the same (``--imu-rate``, default
``PX4_IMU_INTEG_RATE_HZ``). ArduCopter
caps every interval at 0.8 x SCHED_LOOP_RATE (400 Hz: 3 ms, about 333 Hz;
``GCS_MAVLINK::cap_message_interval``); in 4.5 silently, from 4.6 with DENIED (below).
"""

from __future__ import annotations

from quadlink import px4_release
from quadlink.mav import mavlink

PX4_MODES = ("onboard", "normal", "gcs")
"""The link modes a PX4-flavoured ``--mavlink`` URL may give (``URL#mode=NAME``)."""
DEFAULT_URL_MODE = "onboard"
"""The mode of a PX4 ``--mavlink`` URL that says none (module docstring)."""
MODE_SUFFIX = "#mode="

SITL_GCS_OVERRIDES_HZ: dict[str, float] = {
    "LOCAL_POSITION_NED": 50.0,
    "GLOBAL_POSITION_INT": 50.0,
    "ATTITUDE": 50.0,
    "ATTITUDE_QUATERNION": 50.0,
}
"""PX4 SITL's ``mavlink stream -r 50 -s NAME -u $udp_gcs_port_local`` lines
(``ROMFS/px4fmu_common/init.d-posix/px4-rc.mavlink``) for the messages the plant sends
(POSITION_TARGET_LOCAL_NED, ATTITUDE_TARGET, SERVO_OUTPUT_RAW_0 at 50, RC_CHANNELS at 20 and
OPTICAL_FLOW_RAD at 10 are the script's too; the plant has none of them)."""

PX4_IMU_INTEG_RATE_HZ = 200.0
"""PX4's ``IMU_INTEG_RATE`` default: the most HIGHRES_IMU samples a second (module docstring)."""

UNLIMITED_DATA_RATE_HZ = {"GPS_RAW_INT": 5.0}
"""What PX4's "unlimited" (-1: on every new sample) means here: the plant's data rate of that
message (its simulated GPS gives 5 fixes a second)."""

ARDUCOPTER_LOOP_PERIOD_US = 2500
"""ArduCopter's SCHED_LOOP_RATE 400 Hz (``ArduCopter/Parameters.cpp``) as a period."""

PX4_STREAMABLE: frozenset[str] = frozenset(
    {
        "HEARTBEAT", "SYS_STATUS", "EXTENDED_SYS_STATE", "ATTITUDE", "ATTITUDE_QUATERNION",
        "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "GPS_RAW_INT", "BATTERY_STATUS",
        "ACTUATOR_CONTROL_TARGET", "ALTITUDE", "VFR_HUD", "ODOMETRY", "SYSTEM_TIME",
        "HOME_POSITION", "SCALED_IMU", "HIGHRES_IMU", "UTM_GLOBAL_POSITION",
    }
)  # fmt: skip
"""Messages of the plant PX4 has a stream class for (``src/modules/mavlink/streams/*.hpp``,
``mavlink_messages.cpp`` ``streams_list``); PX4 has no RAW_IMU stream. ACTUATOR_CONTROL_TARGET's
class is gone from 1.14 (``px4_streamable``)."""

ARDUPILOT_STREAMABLE: frozenset[str] = frozenset(
    {
        "HEARTBEAT", "SYS_STATUS", "EXTENDED_SYS_STATE", "ATTITUDE", "ATTITUDE_QUATERNION",
        "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "GPS_RAW_INT", "BATTERY_STATUS",
        "VFR_HUD", "SYSTEM_TIME", "HOME_POSITION", "RAW_IMU", "SCALED_IMU", "HIGHRES_IMU",
        "AUTOPILOT_VERSION", "EKF_STATUS_REPORT",
    }
)  # fmt: skip
"""Messages of the plant ArduPilot maps to an ``ap_message`` (``GCS_Common.cpp``,
``GCS_MAVLINK::mavlink_id_to_ap_message_id``): no ALTITUDE, ODOMETRY or
ACTUATOR_CONTROL_TARGET; EKF_STATUS_REPORT (``MSG_EKF_STATUS_REPORT``) is ArduPilot's only.
HIGHRES_IMU only where ``AP_MAVLINK_MSG_HIGHRES_IMU_ENABLED``
(``GCS_config.h``: ``HAL_PROGRAM_SIZE_LIMIT_KB > 1024``; SITL's is 4096, a 1 MB board's 1024,
``--no-highres-imu``)."""


def split_mode(url: str) -> tuple[str, str | None]:
    """``(url, mode)`` of a ``--mavlink`` URL ending in ``#mode=NAME`` (mode None without).

    Raises
    ------
    ValueError
        The mode is not one of ``PX4_MODES``.
    """
    base, sep, mode = url.partition(MODE_SUFFIX)
    if not sep:
        return url, None
    if mode not in PX4_MODES:
        raise ValueError(
            f"link {url!r}: unknown stream mode {mode!r}; PX4's link modes here are "
            f"{', '.join(PX4_MODES)} (gcs: NORMAL plus PX4 SITL's 50 Hz overrides)"
        )
    return base, mode


def px4_streamable(release: px4_release.Px4Release) -> frozenset[str]:
    """The plant's messages ``release`` can stream (``PX4_STREAMABLE``; no
    ACTUATOR_CONTROL_TARGET from 1.14, whose ``streams/ACTUATOR_CONTROL_TARGET.hpp`` went with
    the ``actuator_controls`` topics)."""
    if release.version[:2] < px4_release.FIRST_WITHOUT_ACTUATOR_TARGETS:
        return PX4_STREAMABLE
    return PX4_STREAMABLE - {"ACTUATOR_CONTROL_TARGET"}


def ardupilot_streamable(highres_imu: bool) -> frozenset[str]:
    """The plant's messages ArduCopter knows, HIGHRES_IMU only on a board that has it."""
    return ARDUPILOT_STREAMABLE if highres_imu else ARDUPILOT_STREAMABLE - {"HIGHRES_IMU"}


def px4_mode_rates(release: px4_release.Px4Release, mode: str) -> dict[str, float]:
    """Default rates (Hz) of the plant's messages on a PX4 link in ``mode`` (``PX4_MODES``):
    the release's table (``quadlink.px4_release.default_stream_rates``, "unlimited" as
    ``UNLIMITED_DATA_RATE_HZ``), HEARTBEAT 1 Hz, ``gcs`` with ``SITL_GCS_OVERRIDES_HZ``."""
    if mode not in PX4_MODES:
        raise ValueError(f"unknown PX4 link mode {mode!r}: use {', '.join(PX4_MODES)}")
    table = px4_release.default_stream_rates(release, "normal" if mode == "gcs" else mode)
    rates = {"HEARTBEAT": 1.0}
    for name, hz in table.items():
        rates[name] = UNLIMITED_DATA_RATE_HZ.get(name, 0.0) if hz < 0 else hz
    if mode == "gcs":
        rates.update(SITL_GCS_OVERRIDES_HZ)
    streamable = px4_streamable(release)
    return {name: hz for name, hz in rates.items() if name in streamable}


ARDUPILOT_START_HZ = {"HEARTBEAT": 1.0}
"""What a new ArduCopter link streams (module docstring)."""


def capped_interval_us(
    ardupilot: bool, name: str, interval_us: int, imu_rate_hz: float = PX4_IMU_INTEG_RATE_HZ
) -> int:
    """The interval (µs) a stream of ``name`` asked at ``interval_us`` (> 0) really gets:
    PX4's HIGHRES_IMU at most ``imu_rate_hz`` (its IMU_INTEG_RATE); ArduCopter 4.5's whole
    milliseconds (``interval_us / 1000``, at least 1 ms, at most 60 s;
    ``GCS_MAVLINK::set_message_interval``) and at least ``cap_message_interval``'s 3 ms."""
    if ardupilot:
        ms = 1 if interval_us < 1000 else min(interval_us // 1000, 60_000)
        return max(ms, ARDUCOPTER_LOOP_PERIOD_US // 800) * 1000
    if name == "HIGHRES_IMU":
        return max(interval_us, round(1e6 / imu_rate_hz))
    return interval_us


def set_interval_refusal(
    ardupilot: bool, name: str | None, streamable: frozenset[str]
) -> int | None:
    """The MAV_RESULT refusing MAV_CMD_SET_MESSAGE_INTERVAL for message ``name`` (None: an id
    the plant has no message for), or None when it is taken.

    PX4 (``mavlink_receiver.cpp``, ``MavlinkReceiver::set_message_interval``, 1.13 to 1.16):
    HEARTBEAT, and an id with no stream class (``get_stream_name`` nullptr), give an error,
    acknowledged FAILED. ArduCopter 4.5 (``GCS_Common.cpp``, ``GCS_MAVLINK::set_message_interval``
    → ``set_mavlink_message_id_interval``): an id with no ``ap_message`` (compiled out
    included) is FAILED. (ArduPilot 4.6 and later answer it DENIED, and DENIED a rate above
    0.8 x SCHED_LOOP_RATE, ArduPilot PR 28144; 4.5 accepts and caps it.)
    """
    if name is None or name not in streamable:
        return mavlink.MAV_RESULT_FAILED
    if not ardupilot and name == "HEARTBEAT":
        return mavlink.MAV_RESULT_FAILED
    return None


def request_message_refusal(ardupilot: bool) -> int:
    """MAV_CMD_REQUEST_MESSAGE for an id the firmware cannot send: PX4 DENIED
    (``MavlinkReceiver::handle_request_message_command``), ArduPilot FAILED
    (``GCS_MAVLINK::handle_command_request_message``, no ``ap_message``)."""
    return mavlink.MAV_RESULT_FAILED if ardupilot else mavlink.MAV_RESULT_DENIED
