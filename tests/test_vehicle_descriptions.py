"""The vehicle descriptions the pure modules hold and the files that describe the same vehicles."""

from __future__ import annotations

from offboard.control.vehicle import PAPER_VEHICLE
from offboard.nominal_vehicle import load_vehicle


def test_the_controllers_default_vehicle_is_the_nominal_file():
    """``LyapunovController()`` flies ``offboard.control.vehicle.PAPER_VEHICLE`` (no file read
    in the pure controller); ``offboard/vehicles/ardrone2.toml`` must describe the same vehicle."""
    assert load_vehicle() == PAPER_VEHICLE
