"""The offboard's flight log (``--log``): one CSV row per answered sample once armed, columns
``quadlink.logs.FLIGHT_LOG_COLUMNS`` (vehicle time, NED, FRD body, scalar-last quaternions)."""

from __future__ import annotations

import csv
from typing import TextIO

import numpy as np

from estimators.kinematics import v_body_from_ned
from offboard.control import Command, Reference, State
from offboard.telemetry import Telemetry
from quadlink.logs import FLIGHT_LOG_COLUMNS

NO_ATTITUDE = np.array([0.0, 0.0, 0.0, 1.0])
"""q_d logged while the controller does not fly (the identity)."""


class FlightLog:
    """Writes the rows to ``file`` (a ``quadlink.durable.DurableLog`` in ``offboard --log``:
    whole lines, flushed often), the header first."""

    def __init__(self, file: TextIO) -> None:
        self._writer = csv.writer(file)
        self._writer.writerow(FLIGHT_LOG_COLUMNS)

    def write(
        self,
        tel: Telemetry,
        t_mission_s: float,
        active: bool,
        ref: Reference,
        state: State | None,
        q_d: np.ndarray | None,
        cmd: Command,
    ) -> None:
        """One row: the sample ``tel``, its mission time (s), whether the controller flew it,
        the reference, the state the controller was given (None: velocity rotated from the
        sample), the desired attitude (None: identity) and the command sent."""
        q_d = NO_ATTITUDE if q_d is None else q_d
        v_b = state.v_body if state is not None else v_body_from_ned(tel.q, tel.v_ned)
        row = [tel.t_s, t_mission_s, int(active), *ref.p, *ref.v, ref.yaw, *tel.p_ned, *v_b,
               *tel.q, *tel.gyro_rad_s, *q_d, cmd.thrust_n, *cmd.torque_nm,
               int(cmd.saturated)]  # fmt: skip
        self._writer.writerow(f"{x:.9g}" for x in row)
