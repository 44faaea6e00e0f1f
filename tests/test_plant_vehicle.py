"""The plant's vehicle description file: packaged default, shared keys, clear errors."""

import tomllib
from pathlib import Path

import numpy as np
import pytest

from plant_sitl import load_vehicle_model

ROOT = Path(__file__).resolve().parents[1]
PLANT_FILE = ROOT / "plant_sitl" / "vehicles" / "ardrone2.toml"
NOMINAL_FILE = ROOT / "offboard" / "vehicles" / "ardrone2.toml"


def test_default_is_the_papers_ardrone() -> None:
    veh = load_vehicle_model()
    assert veh.name == "ardrone2"
    assert veh.mass_kg == 0.5
    assert veh.inertia_kg_m2 == (0.0027, 0.0029, 0.0053)
    assert veh.arm_length_m == 0.127 and veh.c_d_m == 0.0033
    np.testing.assert_array_equal(veh.J, np.diag([0.0027, 0.0029, 0.0053]))
    assert veh.thrust_max_n == 12.0
    assert veh.slung_load.cable_length_m == 1.0
    assert load_vehicle_model(PLANT_FILE) == veh


def test_vehicle_table_shares_the_nominal_keys_and_values() -> None:
    plant = tomllib.loads(PLANT_FILE.read_text())["vehicle"]
    nominal = tomllib.loads(NOMINAL_FILE.read_text())["vehicle"]
    assert set(nominal) <= set(plant)
    for key, value in nominal.items():
        assert plant[key] == value, key


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "vehicle.toml"
    p.write_text(text)
    return p


def test_missing_file_names_the_path(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"nope\.toml not found"):
        load_vehicle_model(tmp_path / "nope.toml")


def test_bad_toml_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"vehicle\.toml: not valid TOML"):
        load_vehicle_model(_write(tmp_path, "[vehicle\nmass_kg = 1"))


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("mass_kg = 0.5\n", "", r"missing key\(s\) mass_kg in \[vehicle\]"),
        ("[drag]\n", "[drags]\n", r"missing table \[drag\]"),
        ("mass_kg = 0.5", "mass_kg = -0.5", "mass_kg must be finite and > 0"),
        ("mass_kg = 0.5", 'mass_kg = "heavy"', "mass_kg must be a number"),
        ("cable_length_m = 1.0", "cable_length_m = 1.0\ncable_lenght_m = 2", "unknown key"),
        ("[0.0027, 0.0029, 0.0053]", "[0.0027, 0.0029]", "inertia_kg_m2 must list 3"),
        ("position_m = 0.0015", "position_m = -1.0", "position_m must be finite and >= 0"),
        ("motor_time_constant_s = 0.01", "motor_time_constant_s = -0.01", "motor_time_constant"),
    ],
)
def test_bad_content_names_file_and_key(tmp_path: Path, old: str, new: str, message: str) -> None:
    text = PLANT_FILE.read_text()
    assert old in text
    with pytest.raises(ValueError, match=r"vehicle\.toml: .*" + message):
        load_vehicle_model(_write(tmp_path, text.replace(old, new, 1)))


def test_nominal_only_file_is_refused_with_a_hint() -> None:
    with pytest.raises(ValueError, match=r"missing table \[drag\].*complete file"):
        load_vehicle_model(NOMINAL_FILE)
