"""A simulated flight battery for BATTERY_STATUS and SYS_STATUS (pure, no I/O).

Not part of the paper: ground stations refuse to show a vehicle without a battery as flyable,
so the vehicle has one, sized like the AR.Drone 2.0's (3S LiPo, 1000 mAh). The current follows
the commanded thrust (``hover_current_a`` at hover, ``idle_current_a`` disarmed) and the
voltage falls linearly with the charge used; the vehicle never runs flat (it stops at 10 %,
or where it started when it started lower: ``plant-sitl --battery-charge``).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Battery:
    """Charge bookkeeping: call :meth:`update` with the thrust fraction and elapsed time."""

    capacity_mah: float = 1000.0
    cells: int = 3
    cell_full_v: float = 4.2
    cell_empty_v: float = 3.5
    hover_current_a: float = 8.0
    idle_current_a: float = 0.3
    used_mah: float = 0.0
    current_a: float = 0.0

    def update(self, thrust_fraction_of_hover: float, dt_s: float) -> None:
        """Draw current for ``dt_s`` seconds at a thrust that is this fraction of hover."""
        load = max(float(thrust_fraction_of_hover), 0.0)
        self.current_a = self.idle_current_a + self.hover_current_a * load**1.5
        limit = max(0.9 * self.capacity_mah, self.used_mah)
        self.used_mah = min(self.used_mah + self.current_a * dt_s / 3.6, limit)

    @classmethod
    def charged(cls, charge: float) -> Battery:
        """A battery that starts with ``charge`` (0-1) of its capacity left.

        Raises
        ------
        ValueError
            ``charge`` is not within [0, 1].
        """
        if not 0.0 <= charge <= 1.0:
            raise ValueError(f"--battery-charge must be within [0, 1], got {charge}")
        battery = cls()
        battery.used_mah = (1.0 - charge) * battery.capacity_mah
        return battery

    @property
    def remaining(self) -> float:
        """Charge left, 0-1."""
        return 1.0 - self.used_mah / self.capacity_mah

    @property
    def voltage_v(self) -> float:
        """Pack voltage, V."""
        cell = self.cell_empty_v + (self.cell_full_v - self.cell_empty_v) * self.remaining
        return self.cells * cell
