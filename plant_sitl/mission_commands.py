"""What the vehicle does with the mission's messages and commands (split from
``plant_sitl.commands``, whose handler hands them here).

The mission protocol's messages go to ``plant_sitl.mission_protocol`` and its actions are
carried out (``plant_sitl.mission_service``); entering the mission mode (PX4 AUTO.MISSION,
ArduCopter AUTO) builds the :class:`~plant_sitl.mission_exec.MissionRun` the vehicle's loops
then fly; MAV_CMD_MISSION_START and MAV_CMD_DO_SET_MISSION_CURRENT are answered here:

- MAV_CMD_MISSION_START: PX4 (``Commander::handle_command``) enters AUTO.MISSION, and its
  navigator (``Navigator::run``) makes param1 (the first item, if finite, >= 0 and in the
  list) the current item; ArduCopter
  (``GCS_MAVLINK_Copter::handle_MAV_CMD_MISSION_START``) denies a first or last item other than
  0 (DENIED) and otherwise enters AUTO (FAILED when it cannot). param2 (the last item) is not
  emulated on PX4: refused with UNSUPPORTED when given (plant-sitl's own).
- MAV_CMD_DO_SET_MISSION_CURRENT: param1 becomes the current item, out of the list FAILED
  (PX4 ``Navigator::run``: -1 leaves it as it is; ArduPilot
  ``GCS_MAVLINK::handle_command_do_set_mission_current``); a mission being flown goes there
  at once. param2 (reset the jump counters) is taken: a new run starts with fresh counters.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

from plant_sitl import mission_service as service
from plant_sitl.mission_actions import View
from plant_sitl.navigator import MISSION
from plant_sitl.rotation import yaw_from_quat
from plant_sitl.streams import geodetic_from_ned
from quadlink import arducopter as ac
from quadlink import px4
from quadlink.mav import mavlink

if TYPE_CHECKING:
    from plant_sitl.command_params import Command
    from plant_sitl.link import Link
    from plant_sitl.server import VehicleServer

LOITER = (px4.MAIN_AUTO, px4.SUB_AUTO_LOITER)


class MissionCommands:
    """The mission's handlers of ``vehicle`` (a ``VehicleServer``)."""

    def __init__(self, vehicle: VehicleServer) -> None:
        self.vehicle = vehicle
        self.reports = service.Reports()

    @property
    def mission_mode(self):
        """The firmware's mission mode: ArduCopter's AUTO or PX4's AUTO.MISSION."""
        return ac.AUTO if self.vehicle.ardupilot else MISSION

    def view(self) -> View:
        """What the mission protocol reads of the vehicle."""
        v = self.vehicle
        home = geodetic_from_ned(v.flight.navigator.home_ned, v.config.home)
        return View(v.config.system_id, v.config.component_id, v.ardupilot, home, v.now_us)

    # --- the protocol --------------------------------------------------------------------------
    def handle(self, link: Link, msg) -> None:
        """One message of the mission protocol (``target_system`` already checked)."""
        v = self.vehicle
        actions = v.mission_protocol.handle(msg, v.links.index(link), self.view(), v.missions)
        self._apply(actions)

    def _apply(self, actions) -> None:
        v = self.vehicle
        replaced = service.apply_actions(actions, v.links, v.statustext, v.missions,
                                         v.mission_protocol)  # fmt: skip
        if replaced and v.flight.mission is not None and self._in_mission_mode():
            self.start(rebuild=True)  # a new mission while flying one: flown from its current

    def tick(self) -> None:
        """Once per tick: the protocol's re-requests and time-outs, the run's events, the 1 Hz
        MISSION_CURRENT."""
        v = self.vehicle
        if v.mission_protocol.busy:
            self._apply(v.mission_protocol.tick(self.view()))
        run = v.flight.mission
        if run is not None and run.events:
            service.send_events(run, v.links, v.statustext, self.reports, v.mission_protocol,
                                self._current_args)  # fmt: skip
        service.send_reports(v.now_us, v.links, self.reports, v.ardupilot, self._current_args)

    def _in_mission_mode(self) -> bool:
        return self.vehicle.commander.mode == self.mission_mode

    def _current_args(self) -> tuple[int, int, int, int]:
        v = self.vehicle
        mode = "mission" if self._in_mission_mode() else "other"
        if not v.ardupilot and v.commander.mode == LOITER:
            mode = "loiter"
        return service.mission_current_args(v.flight.mission, v.mission_protocol, v.missions,
                                            v.ardupilot, mode, self.reports.started)  # fmt: skip

    # --- the mission mode ----------------------------------------------------------------------
    def entering(self, mode) -> bool:
        """Whether a request for ``mode`` enters the mission mode (it is not in it yet)."""
        return mode == self.mission_mode and not self._in_mission_mode()

    def check(self, mode) -> list[str]:
        """Before a request for ``mode``: set the commander's ``mission_refusal`` from the
        stored mission, and return what the firmware says first when it refuses (ArduCopter:
        "Auto: Missing Takeoff Cmd", then the commander's "... init failed")."""
        v = self.vehicle
        if not self.entering(mode):
            return []
        armed_on_ground = v.commander.armed and v.on_ground
        refusal = service.start_refusal(v.missions, v.ardupilot, armed_on_ground)
        if refusal is not None and refusal.startswith("Auto:"):
            v.commander.mission_refusal = "Mode change to AUTO failed: init failed"
            return [refusal]
        v.commander.mission_refusal = refusal
        return []

    def start(self, rebuild: bool = False) -> None:
        """Build the run of the stored mission (``rebuild``: the mission changed, or its current
        item, while it is flown) and engage it from the estimate."""
        v = self.vehicle
        run = v.flight.mission
        if run is not None and run.finished and not rebuild:
            v.mission_protocol.current_seq = 0  # a finished mission starts over
        settings = dataclasses.replace(
            v.flight.mission_settings, takeoff_alt_m=v.flight.navigator.settings.takeoff_alt_m
        )
        run = service.new_run(v.missions, v.mission_protocol, v.ardupilot, settings,
                              v.flight.navigator.home_ned, v.config.home,
                              v.flight.autopilot.gains.k_p_per_s)  # fmt: skip
        s = v.sensor_sample()
        run.engage(s.p_ned, yaw_from_quat(s.q), v.on_ground)
        v.flight.mission = run
        self.reports.started = self.reports.started and not rebuild

    # --- commands ------------------------------------------------------------------------------
    def command(self, link: Link, msg, command: Command, commands) -> None:
        """MAV_CMD_MISSION_START or MAV_CMD_DO_SET_MISSION_CURRENT (module docstring);
        ``commands`` is the ``Commands`` whose answers are used."""
        v, cmd = self.vehicle, command.command
        n = len(v.mission_protocol.listed(self.view(), v.missions, 0))
        if cmd == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
            seq = command.param(1, math.nan)
            if seq == -1 and not v.ardupilot:
                commands._ack(link, msg, cmd, mavlink.MAV_RESULT_ACCEPTED)
                return
            if not (0 <= seq < n and seq == int(seq)):
                v.report_rejection(f"Mission current: item {seq:g} is not in the list")
                commands._ack(link, msg, cmd, mavlink.MAV_RESULT_FAILED)
                return
            v.mission_protocol.current_seq = int(seq)
            run = v.flight.mission
            if run is not None and self._in_mission_mode():
                self.start(rebuild=True)
            commands._ack(link, msg, cmd, mavlink.MAV_RESULT_ACCEPTED)
            return
        first, last = command.param(1, 0.0), command.param(2, math.nan)
        if v.ardupilot and (first != 0 or command.param(2, 0.0) != 0):
            commands._ack(link, msg, cmd, mavlink.MAV_RESULT_DENIED)  # first/last not taken
            return
        if not v.ardupilot and math.isfinite(last) and last != 0:
            v.statustext(
                mavlink.MAV_SEVERITY_WARNING,
                "Mission start: a last item is not emulated by plant-sitl",
            )
            commands._ack(link, msg, cmd, mavlink.MAV_RESULT_UNSUPPORTED)
            return
        if not v.ardupilot and 0 <= first < n and first == int(first):
            v.mission_protocol.current_seq = int(first)
        commands._request_mode(link, msg, cmd, self.mission_mode)
