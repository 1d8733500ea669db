"""The ECU knows the truck only through its calibration file: no ECU module imports
the plant, and the calibration's model equals the truck's nominal data."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from ecu_diag.calibration import load_calibration
from plant_sim.params import load_parameter_file, values

ECU_DIR = Path(__file__).parent.parent / "ecu_diag"
OFF_BOARD = {"cli.py"}     # its calibrate and evaluate commands drive the test bench


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    mods = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            mods |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            mods.add(node.module.split(".")[0])
    return mods


@pytest.mark.parametrize("path", sorted(ECU_DIR.rglob("*.py")), ids=lambda p: p.name)
def test_ecu_modules_never_import_the_plant(path):
    mods = _imports(path)
    assert "plant_sim" not in mods
    if path.name not in OFF_BOARD:
        assert "evaluation" not in mods


def test_calibration_model_equals_the_trucks_nominal_data():
    m = load_calibration()["model"]
    p = values(load_parameter_file())
    em, bat = p["electricmotor"], p["buffer"]
    assert (m["k_i"], m["k_a"], m["R_em"], m["tau_U"]) == (em["k_i"], em["k_a"], em["R_em"], em["tau_U"])
    assert m["ratios"] == p["gearbox"]["ratios"] and m["u_em"] == p["mechanicaljoin"]["u_em"]
    assert (m["n_cells"], m["R_i"], m["C_batt"]) == (bat["n_cells"], bat["R_i"], bat["cell_capacity"])
    assert m["soc_table"] == bat["soc_table"] and m["U_oc_table"] == bat["U_oc_table"]
