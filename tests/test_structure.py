"""The structural analysis (spec §4.4): the test design is computed by the Fault
Diagnosis Toolbox from bench/data/structure.toml and checked against the ECU."""

from __future__ import annotations

import ast
import copy
import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("faultdiagnosistoolbox")

from ecu_diag.calibration import load_calibration  # noqa: E402
from ecu_diag.cli import main  # noqa: E402
from bench.structure import StructureError, load_structure  # noqa: E402
from bench.structure.analysis import analyse_system, sensor_placement  # noqa: E402
from bench.structure.data import DEFAULT  # noqa: E402
from bench.structure.model import placement_model, system_model  # noqa: E402

ECU_DIR = Path(__file__).parent.parent / "ecu_diag"
SYSTEMS = (1, 2, 3)


@pytest.fixture(scope="module")
def spec():
    return load_structure()


@pytest.fixture(scope="module")
def analyses(spec):
    cal = load_calibration()
    return {n: analyse_system(spec, n, cal) for n in SYSTEMS}


@pytest.fixture(scope="module")
def placement(spec):
    return sensor_placement(spec)


def _tests():
    spec = load_structure()
    return [(n, t) for n in SYSTEMS for t in spec.system(n).tests]


@pytest.mark.parametrize("system, test", _tests())
def test_every_implemented_test_is_an_mso_or_an_explained_pso(analyses, system, test):
    v = analyses[system]["tests"][test]
    assert v["is_pso"]
    assert v["is_mso"] or v["exception"], f"system {system} {test} is a PSO, not an MSO, without a reason"


@pytest.mark.parametrize("system, test", _tests())
def test_structural_signature_is_the_decision_row_unless_an_exception_says_why(analyses, system, test):
    v = analyses[system]["tests"][test]
    if v["exception"]:
        assert not v["agrees"], "an exception is recorded where signature and decision row agree"
        assert len(v["exception"]) > 40
    else:
        assert v["structural_signature"] == [f for f in analyses[system]["faults"]
                                             if f in v["decision_structure"]]


@pytest.mark.parametrize("system, test", _tests())
def test_a_tests_relations_need_only_signals_the_ecu_test_reads(analyses, system, test):
    assert analyses[system]["tests"][test]["reads_missing"] == []


def test_system3_t6_is_the_spec_mso_plus_the_fuel_mass_path_through_w_gb(analyses):
    t6 = analyses[3]["tests"]["T6"]
    assert t6["redundancy"] == 2 and not t6["is_mso"]
    assert set(t6["structural_signature"]) - set(t6["decision_structure"]) == {"f_w_gb_sens"}
    spec_t6 = set(t6["relations"]) - {"w_gb_sens"}
    msos = [set(x["relations"]) for x in analyses[3]["msos"]]
    assert spec_t6 in msos


def test_a_decision_row_that_disagrees_without_exception_is_inconsistent(spec):
    cal = copy.deepcopy(load_calibration())
    cal["system1"]["tests"]["T3"]["faults"] = ["f_em_R"]          # drop f_batt_sc
    r = analyse_system(spec, 1, cal)
    assert not r["tests"]["T3"]["consistent"] and not r["consistent"]


@pytest.mark.parametrize("system", SYSTEMS)
def test_system_is_consistent_with_the_ecu_and_its_calibration(analyses, system):
    r = analyses[system]
    assert r["consistent"]
    assert set(r["faults"]) == set(load_calibration()[f"system{system}"]["faults"])


@pytest.mark.parametrize("system, relations, msos", [(1, 39, 125), (2, 39, 139), (3, 37, 46)])
def test_relation_and_mso_counts_as_in_the_readme(analyses, system, relations, msos):
    r = analyses[system]
    assert (r["n_equations"], r["n_msos"]) == (relations, msos)
    assert sum(r["mso_size_histogram"].values()) == msos == len(r["mso_sizes"])
    assert r["n_differential_constraints"] == 4


@pytest.mark.parametrize("system", SYSTEMS)
def test_every_fault_detectable_and_isolable_in_model_and_decision_structure(analyses, system):
    r = analyses[system]
    assert r["not_detectable"] == [] and r["full_isolability"] and r["tests_full_isolability"]
    assert all(not v["not_isolable_from"] for v in r["isolability"].values())


@pytest.mark.parametrize("model", ["system1", "system2", "system3", "placement"])
def test_toolbox_lint_finds_no_error_or_warning(spec, model, capsys):
    sm = placement_model(spec) if model == "placement" else system_model(spec, int(model[-1]))
    sm.model.Lint()
    assert "finished with 0 errors and 0 warnings" in capsys.readouterr().out


def test_sensor_placement_claims_of_the_spec(placement):
    p = placement
    # §4.4.3 "two sensors are sufficient to detect": true, but in this model one does:
    # the battery (U_batt, I_batt) is downstream of every fault, nothing acts back on the EM.
    assert p["min_sensors_detect"] == 1 and p["spec"]["detect"] == 2
    assert p["detectability_sets"] == [["I_batt"], ["U_batt"]]
    assert p["detectability_sets_also_with_sensor_faults"]
    # §4.5.3 two sensors detect and isolate (sensors fault-free): true, ten minimal pairs
    assert p["min_sensors_isolate"] == p["spec"]["isolate"] == 2
    assert len(p["isolability_sets"]) == 10
    assert all(len(set(s) & {"U_batt", "I_batt"}) == 1 for s in p["isolability_sets"])
    # §4.4.3 three to also isolate the sensors' faults: true; System 3's choice is one
    assert p["min_sensors_isolate_with_sensor_faults"] == p["spec"]["isolate_with_sensor_faults"] == 3
    assert p["spec"]["choice_is_a_minimal_set"] and p["spec"]["choice_achieves"]
    assert ["U_batt", "U_batt", "w_gb"] in p["isolability_sets_with_sensor_faults"]
    # the toolbox's sets checked by adding the sensors; nothing smaller works
    for check in p["verified"].values():
        assert check["all_sets_achieve"] and check["smaller_sets_achieving"] == []


def test_system3_msos_that_tell_f_em_ki_from_f_w_gb_sens(analyses):
    s = analyses[3]["separating_msos"][0]
    assert s["faults"] == ["f_em_ki", "f_w_gb_sens"]
    # the spec's T6 and the extra T7 built from MSO 45 (calibration [system3.tests.T7])
    assert s["tests_reacting_to_a_not_b"] == ["T6", "T7"]
    assert s["n_msos_a_not_b"] == 7
    assert s["test_selection"] == sorted([d["mso_index"]] for d in s["msos"])
    for d in s["msos"]:
        assert d["contains_balance"] and "w_gb_sens" not in d["known_signals"]
    # the shaft speed has to come from the EM's voltage equation in every one of them
    assert {"em_ohm", "em_torque", "ch_dyn"} <= set(s["relations_in_every_separating_mso"])
    best = s["msos"][0]
    assert best["sensor_faults"] == []
    assert best["structural_signature"] == ["f_em_ki", "f_em_R", "f_pe", "f_batt_sc"]
    assert {b for b in best["known_signals"].values() if b} == {
        "U_em_control", "ice_controller", "T_brake_control", "gear", "SoC_est"}
    order = [step["relations"] for step in best["computation_order"]]
    assert ["d_SoC"] in order and ["em_ohm"] in order      # I_batt from dSoC_est/dt, speed from the EM


@pytest.mark.slow
def test_structure_command_writes_json_and_figures(tmp_path, capsys):
    out = tmp_path / "s3.json"
    assert main(["structure", "--system", "3", "--json", str(out), "--plot", str(tmp_path / "fig")]) == 0
    text = capsys.readouterr().out
    assert "MSOs: 46" in text and "consistent with the ECU: yes" in text
    r = json.loads(out.read_text())
    for key in ("n_equations", "n_msos", "mso_sizes", "isolability", "full_isolability",
                "decision_structure", "structural_signature", "exceptions", "separating_msos",
                "sensor_placement"):
        assert key in r
    assert set(r["decision_structure"]) == set(r["structural_signature"]) == {f"T{k}" for k in range(1, 8)}
    assert set(r["exceptions"]) == {"T6", "T7"}
    assert sorted(p.name for p in (tmp_path / "fig").iterdir()) == [
        "isolability_system3.png", "mso_sizes_system3.png", "structure_system3.png"]


def test_structure_command_bad_model_file_gives_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "structure.toml"
    bad.write_text(DEFAULT.read_text().replace('expr = "T_em - (k_i + f_em_ki)*I_em"',
                                               'expr = "T_em - (k_j + f_em_ki)*I_em"'))
    assert main(["structure", "--system", "1", "--structure", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "em_torque" in err[0] and "k_j" in err[0]


def test_a_test_naming_an_unknown_relation_is_refused(tmp_path):
    bad = tmp_path / "structure.toml"
    bad.write_text(DEFAULT.read_text().replace('T1 = { relations = ["pe", "U_em_sens"] }',
                                               'T1 = { relations = ["pe", "U_em_sensor"] }', 1))
    with pytest.raises(StructureError, match="U_em_sensor"):
        load_structure(bad)


def test_only_the_structure_package_imports_the_toolbox():
    for path in ECU_DIR.rglob("*.py"):
        if "structure" in path.parts:
            continue
        tree = ast.parse(path.read_text())
        mods = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        mods |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
        assert not any(m.split(".")[0] in ("faultdiagnosistoolbox", "sympy") for m in mods), path
    code = ("import sys, ecu_diag.ecu, ecu_diag.cli, ecu_diag.systems.system1, ecu_diag.systems.system2, "
            "ecu_diag.systems.system3; print('faultdiagnosistoolbox' in sys.modules)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.stdout.strip() == "False", p.stderr
