"""What each PX4 release does with an offboard computer, read from the firmware's source.

One row per release this project emulates (``plant-sitl --px4-version``) and recognises
(``offboard --output auto``). Each fact names the file and function of PX4-Autopilot it was read
from; ``docs/conformance.md`` lists them with the tests that hold them.

* ``takes_actuator_targets``: ``src/modules/mavlink/mavlink_receiver.cpp``,
  ``MavlinkReceiver::handle_message_set_actuator_control_target``. 1.13 has it (in OFFBOARD it
  publishes ``controls[0..7]`` to actuator group ``group_mlx`` 0-3, with every controller off);
  from 1.14 on the case is gone from ``handle_message`` and the message is dropped without a
  word. A 1.13 SITL built with the lockstep scheduler refuses it too (``PX4_ERR`` and return);
  plant-sitl as 1.13 behaves as 1.13 on a flight controller, which takes it.
* ``capabilities``: ``src/modules/mavlink/mavlink_main.cpp``,
  ``Mavlink::send_autopilot_capabilities``. 1.13 and 1.14 set bit 10
  (MAV_PROTOCOL_CAPABILITY_SET_ACTUATOR_TARGET); 1.14 does so although it has no handler any
  more, so the release, not the bit, tells whether actuator targets are taken. 1.15 and later
  drop the bit.
* ``flight_sw_version``: ``src/lib/version/version.c``, ``px4_firmware_version``:
  ``major << 24 | minor << 16 | patch << 8 | type``, type 255 for a release tag, 0 for a
  build past one (``FIRMWARE_VERSION_TYPE_DEV``).
* SET_ATTITUDE_TARGET: ``MavlinkReceiver::handle_message_set_attitude_target`` is the same in
  every release here (1.13 to main): two independent branches, ``if (attitude) {...}`` and
  ``if (body_rates) {...}``, ``body_rates`` meaning the roll AND pitch rate ignore bits are
  both clear (the yaw bit does not count). The attitude branch publishes
  ``vehicle_attitude_setpoint`` with ``yaw_sp_move_rate`` = the body yaw rate (roll and pitch
  rates unused); the rates branch publishes ``vehicle_rates_setpoint`` with the three rates
  (NaN where ignored). With both, the commander's OFFBOARD chain enables attitude control
  (``mode_util::getVehicleControlMode``), ``mc_att_control`` republishes the rate setpoint on
  every attitude update and ``mc_rate_control`` flies whichever came last: the message's raw
  rates for one attitude-loop period after each arrival, the attitude loop's output otherwise.
  1.12 had ``else if`` (the rates dropped); it is not emulated.
* Offboard loss: ``COM_OF_LOSS_T`` 1.0 s in every release here (``commander_params.c``).
  Without RC (a companion computer, SITL): 1.13 applies ``COM_OBL_ACT`` (default 0, Land;
  ``state_machine_helper.cpp``, ``set_nav_state``); 1.14 to 1.16 fall back to Position mode
  (``failsafe/failsafe.cpp``, ``Failsafe::checkModeFallback`` with ``COM_OBL_RC_ACT`` 0) and
  hold, since that path does not check for RC (fixed after 1.16.0 by PX4 PR 26289). In every
  release the vehicle returns to OFFBOARD by itself when setpoints come back: the mode the user
  asked for is still OFFBOARD (1.13: only ``nav_state`` changed; 1.14+: the user intended mode).
  The parameter that picks the action is ``offboard_loss_param``: ``COM_OBL_ACT`` in 1.13
  (:data:`COM_OBL_ACT`), ``COM_OBL_RC_ACT`` from 1.14 on (:data:`COM_OBL_RC_ACT`), both default 0.
  The fallback acts at once once ``COM_OF_LOSS_T`` has passed: its takeover mode is ``Always``,
  so ``COM_FAIL_ACT_T``'s hold phase does not apply (``FailsafeBase::checkFailsafe``).
* Refusals (``src/modules/commander/Commander.cpp``, ``Commander::handle_command``): an arming or
  disarming request the state machine denies answers ``VEHICLE_CMD_RESULT_TEMPORARILY_REJECTED``
  (already armed / disarmed: ACCEPTED); the disarm in the air says ``disarm_denied_text``
  (``Commander::disarm``: 1.15 "Disarming denied: not landed", 1.14 "Disarming denied! Not
  landed"; 1.13 is taken as 1.14, its tag was not read). A DO_SET_MODE (and the SET_MODE message,
  which ``MavlinkReceiver::handle_message_set_mode`` turns into that command, answered by the
  commander with a COMMAND_ACK for 176) that the mode requirements refuse answers
  TEMPORARILY_REJECTED; ``Commander::printRejectMode`` says "Switching to <mode> is currently not
  available" only to a sender of component 190 (:data:`REJECT_MODE_TEXT_COMPONENT`). An unknown
  command answers UNSUPPORTED (the ``default:`` case).
* NAV_TAKEOFF (``src/modules/navigator/takeoff.cpp``, ``Takeoff::set_takeoff_position``): up to
  1.14 (``takeoff_raises_to_minimum``) an altitude below the vehicle + ``MIS_TAKEOFF_ALT`` is
  raised to that, with the critical "Using minimum takeoff altitude: <MIS_TAKEOFF_ALT> m" (no
  altitude: the same, as info); from 1.15 (PX4 PR 20908) the altitude given is flown as it is,
  one below the vehicle becomes the vehicle's own with the critical "Already higher than
  takeoff altitude" (the take-off is then done at once and the vehicle holds; no altitude:
  "Using default takeoff altitude"). The command is ACCEPTED either way: the altitude plays no
  part in ``Commander::handle_command``'s answer.
* Default streams: ``src/modules/mavlink/mavlink_main.cpp``,
  ``Mavlink::configure_streams_to_default``, the ``MAVLINK_MODE_NORMAL`` and
  ``MAVLINK_MODE_ONBOARD`` cases (``default_stream_rates``, for the messages plant-sitl sends).
  The rates are the same from 1.13 to 1.16 but for NORMAL's GPS_RAW_INT (1 Hz in 1.13 and
  1.14, 5 Hz from 1.15) and ONBOARD's ACTUATOR_CONTROL_TARGET0 (10 Hz, 1.13 only).
"""

from __future__ import annotations

from dataclasses import dataclass

FIRMWARE_VERSION_TYPE_OFFICIAL = 255
"""``FIRMWARE_VERSION_TYPE_OFFICIAL``: a build of a release tag."""

# MAVLink's MAV_PROTOCOL_CAPABILITY bits by value, so that this table stays pure (no pymavlink):
# the plant's commander reads it (tests/test_px4_releases.py checks the sums against pymavlink's).
_CAPS_1_13 = (
    1  # MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | 2  # MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | 4  # MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | 8  # MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | 16  # MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | 32  # MAV_PROTOCOL_CAPABILITY_FTP
    | 64  # MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | 128  # MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | 1024  # SET_ACTUATOR_TARGET (RESERVED3 in today's common.xml)
    | 2048  # MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION
    | 8192  # MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | 16384  # MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | 32768  # MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)
CAPABILITY_SET_ACTUATOR_TARGET = 1024
"""AUTOPILOT_VERSION capability bit 10 (MAV_PROTOCOL_CAPABILITY_SET_ACTUATOR_TARGET until the
message was deprecated)."""
_CAPS_1_15 = _CAPS_1_13 & ~CAPABILITY_SET_ACTUATOR_TARGET


@dataclass(frozen=True)
class Px4Release:
    """One PX4 release's behaviour towards an offboard computer (module docstring).

    Parameters
    ----------
    version : tuple of int
        (major, minor, patch) of the release tag emulated.
    takes_actuator_targets : bool
        Whether SET_ACTUATOR_CONTROL_TARGET reaches the motors in OFFBOARD.
    capabilities : int
        AUTOPILOT_VERSION ``capabilities`` as the release sends them.
    offboard_loss_no_rc : str
        What the release does on offboard loss without RC: "land" or "position" (hold).
    offboard_loss_param : str
        The parameter choosing that action without RC: "COM_OBL_ACT" (1.13) or
        "COM_OBL_RC_ACT" (1.14 on).
    takeoff_raises_to_minimum : bool
        NAV_TAKEOFF below the vehicle + MIS_TAKEOFF_ALT climbs to that (1.13, 1.14); else an
        altitude below the vehicle stays there (1.15 on).
    disarm_denied_text : str
        The STATUSTEXT of a disarm refused in the air.
    """

    version: tuple[int, int, int]
    takes_actuator_targets: bool
    capabilities: int
    offboard_loss_no_rc: str
    offboard_loss_param: str = "COM_OBL_RC_ACT"
    takeoff_raises_to_minimum: bool = False
    disarm_denied_text: str = "Disarming denied: not landed"

    @property
    def offboard_loss_actions(self) -> dict[int, str]:
        """The values of ``offboard_loss_param`` emulated, and what each does (module doc)."""
        return COM_OBL_ACT if self.offboard_loss_param == "COM_OBL_ACT" else COM_OBL_RC_ACT

    @property
    def flight_sw_version(self) -> int:
        """AUTOPILOT_VERSION ``flight_sw_version`` of the release tag (``px4_firmware_version``)."""
        return version_number(self.version)

    @property
    def name(self) -> str:
        """ "PX4 1.14.3"."""
        return "PX4 " + ".".join(str(c) for c in self.version)


COM_OF_LOSS_T_S = 1.0
"""PX4's default ``COM_OF_LOSS_T`` (s) in every release here."""

COM_OBL_ACT: dict[int, str] = {0: "land", 1: "hold", 2: "return", 3: "terminate", 4: "lockdown"}
"""1.13's ``COM_OBL_ACT`` (offboard loss, no RC; ``commander_params.c``, acted on in
``state_machine_helper.cpp`` ``set_offboard_loss_nav_state``), value -> action; -1 (Disabled)
is not emulated. Hold is AUTO.LOITER; terminate and lockdown stop the motors."""
COM_OBL_RC_ACT: dict[int, str] = {
    0: "position",
    3: "return",
    4: "land",
    5: "hold",
    6: "terminate",
    7: "disarm",
}
"""1.14+'s ``COM_OBL_RC_ACT`` (``failsafe.cpp``, ``Failsafe::fromOffboardLossActParam``), value ->
action; 1 (Altitude) and 2 (Manual/Stabilized) are not emulated (plant-sitl has no such modes).
Position is POSCTL (it holds without sticks), Hold AUTO.LOITER."""
REJECT_MODE_TEXT_COMPONENT = 190
"""MAV_COMP_ID_MISSIONPLANNER: only a DO_SET_MODE from this component gets PX4's "Switching to ...
is currently not available" (``Commander::handle_command``, ``cmd.source_component == 190``)."""

_TEXT_1_14 = "Disarming denied! Not landed"
RELEASES: dict[tuple[int, int], Px4Release] = {
    (1, 13): Px4Release((1, 13, 3), True, _CAPS_1_13, "land", "COM_OBL_ACT", True, _TEXT_1_14),
    (1, 14): Px4Release(
        (1, 14, 3),
        False,
        _CAPS_1_13,
        "position",
        takeoff_raises_to_minimum=True,
        disarm_denied_text=_TEXT_1_14,
    ),
    (1, 15): Px4Release((1, 15, 4), False, _CAPS_1_15, "position"),
    (1, 16): Px4Release((1, 16, 0), False, _CAPS_1_15, "position"),
}
"""The releases emulated, by (major, minor); the patch is the one whose source was read."""
DEFAULT_RELEASE = (1, 13)
"""plant-sitl's default: the last release that takes the paper's actuator targets."""
FIRST_WITHOUT_ACTUATOR_TARGETS = (1, 14)


def release(major_minor: tuple[int, int]) -> Px4Release:
    """The emulated release ``(major, minor)``; ValueError naming those there are."""
    try:
        return RELEASES[tuple(major_minor)[:2]]
    except KeyError:
        known = ", ".join(f"{a}.{b}" for a, b in RELEASES)
        raise ValueError(
            f"PX4 {major_minor[0]}.{major_minor[1]} is not emulated: choose one of {known}"
        ) from None


def version_number(
    version: tuple[int, int, int], kind: int = FIRMWARE_VERSION_TYPE_OFFICIAL
) -> int:
    """AUTOPILOT_VERSION's packing of a release, ``major << 24 | minor << 16 | patch << 8 |
    type``, as PX4's ``px4_firmware_version`` and ArduPilot's ``AP_FWVersion`` both send it."""
    major, minor, patch = version
    return (major << 24) | (minor << 16) | (patch << 8) | kind


def release_of(flight_sw_version: int) -> tuple[int, int, int] | None:
    """``(major, minor, patch)`` an AUTOPILOT_VERSION ``flight_sw_version`` says, or None when
    it says nothing (0: a build that reports no version)."""
    v = int(flight_sw_version)
    if v == 0:
        return None
    return (v >> 24) & 0xFF, (v >> 16) & 0xFF, (v >> 8) & 0xFF


_ONBOARD_HZ: dict[str, float] = {
    "HIGHRES_IMU": 50.0, "LOCAL_POSITION_NED": 30.0, "ATTITUDE": 100.0, "ALTITUDE": 10.0,
    "ODOMETRY": 30.0, "ATTITUDE_QUATERNION": 50.0, "BATTERY_STATUS": 0.5,
    "EXTENDED_SYS_STATE": 5.0, "GLOBAL_POSITION_INT": 50.0, "GPS_RAW_INT": -1.0,
    "HOME_POSITION": 0.5, "SYS_STATUS": 5.0, "SYSTEM_TIME": 1.0, "VFR_HUD": 10.0,
    "UTM_GLOBAL_POSITION": 1.0,
}  # fmt: skip
_NORMAL_HZ: dict[str, float] = {
    "ALTITUDE": 1.0, "ATTITUDE": 15.0, "ATTITUDE_QUATERNION": 10.0, "BATTERY_STATUS": 0.5,
    "EXTENDED_SYS_STATE": 1.0, "GLOBAL_POSITION_INT": 5.0, "GPS_RAW_INT": 5.0,
    "HOME_POSITION": 0.5, "LOCAL_POSITION_NED": 1.0, "SYS_STATUS": 1.0, "VFR_HUD": 4.0,
    "UTM_GLOBAL_POSITION": 0.5,
}  # fmt: skip
STREAM_MODES = ("normal", "onboard")
"""The MAVLink modes whose defaults ``default_stream_rates`` gives."""


def default_stream_rates(rel: Px4Release, mode: str) -> dict[str, float]:
    """Rates (Hz; -1 unlimited: on every new sample) ``rel`` streams by default on a link in
    MAVLINK_MODE_NORMAL or MAVLINK_MODE_ONBOARD (``mode`` "normal" or "onboard"), for the
    messages plant-sitl sends (module docstring). HEARTBEAT is in no mode's table: PX4 adds it
    at 1 Hz to every link (``Mavlink::task_main``).

    Raises
    ------
    ValueError
        ``mode`` is not one of ``STREAM_MODES``.
    """
    if mode not in STREAM_MODES:
        raise ValueError(f"no default streams for mode {mode!r}: use {', '.join(STREAM_MODES)}")
    rates = dict(_ONBOARD_HZ if mode == "onboard" else _NORMAL_HZ)
    if mode == "normal" and rel.version[:2] < (1, 15):
        rates["GPS_RAW_INT"] = 1.0
    if mode == "onboard" and rel.version[:2] < FIRST_WITHOUT_ACTUATOR_TARGETS:  # 1.13
        rates["ACTUATOR_CONTROL_TARGET"] = 10.0
    return rates
