"""The PARAM protocol of the vehicle: PARAM_REQUEST_LIST, PARAM_REQUEST_READ, PARAM_SET.

Every answer is a PARAM_VALUE with the parameter's name, value, type, the number of parameters
and its index (MAVLink's parameter protocol). A PARAM_SET that cannot be applied (unknown,
read-only, out of bounds, wrong type) is answered with the unchanged value, as the protocol
asks, and a STATUSTEXT that says why; an applied one is answered on every link, so that all
ground stations see the change.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from plant_sitl.params import (
    Parameter,
    arducopter_parameters,
    decode,
    encode,
    vehicle_parameters,
)

if TYPE_CHECKING:
    from plant_sitl.link import Link
    from plant_sitl.server import VehicleServer


def _param_id(raw) -> str:
    text = raw.decode("ascii", "replace") if isinstance(raw, bytes) else str(raw)
    return text.split("\x00", 1)[0]


class ParamProtocol:
    """The vehicle's parameters over MAVLink."""

    def __init__(self, vehicle: VehicleServer) -> None:
        self.vehicle = vehicle
        self.bytewise = not vehicle.ardupilot  # ArduPilot: C-cast floats
        make = arducopter_parameters if vehicle.ardupilot else vehicle_parameters
        self.params: list[Parameter] = make(vehicle)
        self._index = {p.name: i for i, p in enumerate(self.params)}

    def _send(self, link: Link, index: int) -> None:
        p = self.params[index]
        link.conn.mav.param_value_send(
            p.name.encode("ascii"),
            encode(p.kind, p.get(), self.bytewise),
            p.kind,
            len(self.params),
            index,
        )

    def handle(self, link: Link, msg) -> bool:
        """Answer ``msg`` if it is a PARAM message for this vehicle; True when it was one."""
        kind = msg.get_type()
        if kind not in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            return False
        v = self.vehicle
        if msg.target_system not in (0, v.config.system_id):
            link.rx.wrong_target += 1
            return True
        if kind == "PARAM_REQUEST_LIST":
            for i in range(len(self.params)):
                self._send(link, i)
            return True
        name = _param_id(msg.param_id)
        if kind == "PARAM_REQUEST_READ" and 0 <= msg.param_index < len(self.params):
            self._send(link, msg.param_index)
            return True
        index = self._index.get(name)
        if index is None:
            v.report_rejection(f"Unknown parameter {name!r}")
            return True
        if kind == "PARAM_SET":
            self._set(link, index, msg)
        else:
            self._send(link, index)
        return True

    def _set(self, link: Link, index: int, msg) -> None:
        v, p = self.vehicle, self.params[index]
        if self.bytewise and msg.param_type != p.kind:  # ArduPilot takes any type's float
            v.report_rejection(f"{p.name}: type {msg.param_type} given, {p.kind} expected")
            self._send(link, index)
            return
        value = decode(p.kind, msg.param_value, self.bytewise)
        reason = p.check(value)
        if reason is not None:
            v.report_rejection(f"Param set denied: {reason}")
            self._send(link, index)
            return
        p.set(value)
        v.log(f"param {p.name} = {value:g}")
        for each in v.links:
            self._send(each, index)
