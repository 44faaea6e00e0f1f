"""Does the vehicle respond to what the offboard sends? A take-off that never leaves the ground.

A vehicle may take arming and the offboard mode and then ignore the targets without a word
(ArduPilot has no handler for SET_ACTUATOR_CONTROL_TARGET; a PX4 >= 1.14 that does not say its
version; a mixer that drops the actuator group). The check (pure, no I/O): from the arming on,
while the controller asks for more than ``thrust_ratio`` times the nominal weight, it adds up
the vehicle time; when that reaches ``window_s`` and the vehicle has not risen ``rise_m`` above
where it armed, the motors did not respond. A vehicle that rises once is answered for good; a
vehicle taken over in flight is not checked.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class MotorResponseCheck:
    """The no-response check of one take-off (module docstring); ``weight_n`` is the nominal
    vehicle's weight (N)."""

    weight_n: float
    window_s: float = 1.5
    rise_m: float = 0.05
    thrust_ratio: float = 1.1
    done: bool = False
    _z0_m: float | None = None
    _last_t_s: float | None = None
    _pushing_s: float = 0.0

    def update(self, t_s: float, z_ned_m: float, thrust_n: float) -> str | None:
        """One armed sample (vehicle time, NED height, the thrust asked for): the reason when
        the motors are found not to respond (once), else None."""
        if self.done:
            return None
        if self._z0_m is None:
            self._z0_m, self._last_t_s = float(z_ned_m), float(t_s)
            return None
        dt_s, self._last_t_s = float(t_s) - self._last_t_s, float(t_s)
        if self._z0_m - float(z_ned_m) > self.rise_m:
            self.done = True
            return None
        if thrust_n > self.thrust_ratio * self.weight_n:
            self._pushing_s += max(dt_s, 0.0)
        if self._pushing_s < self.window_s:
            return None
        self.done = True
        return (
            f"no motor response: {self._pushing_s:.1f} s asking for more than "
            f"{self.thrust_ratio:g} x the nominal weight and the vehicle has not left the ground"
        )
