"""plant_sitl and offboard never import each other (MAVLink is their only contract), so each
process carries its own copy of the signing guard, the durable log writer and the datagram
screen. The copies must not
drift apart: apart from the module docstring naming the other copy, they are the same code."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _code_without_docstring(path: Path) -> str:
    tree = ast.parse(path.read_text())
    body = tree.body
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        body = body[1:]
    return ast.dump(ast.Module(body=body, type_ignores=[]))


@pytest.mark.parametrize("name", ["signing.py", "durable.py", "frames.py"])
def test_per_process_copies_are_the_same_code(name):
    plant, offboard = ROOT / "plant_sitl" / name, ROOT / "offboard" / name
    assert _code_without_docstring(plant) == _code_without_docstring(offboard), (
        f"plant_sitl/{name} and offboard/{name} have drifted apart: change both"
    )
