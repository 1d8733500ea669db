"""The structural analysis with the road unknown (bench/structure/road.py): the flat road
with a known mass gives what it gave, the unknown road costs Systems 2 and 3 f_em_ki, and
the road signals' placement is what the search, the toolbox and docs/structure.md say."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("faultdiagnosistoolbox")

from ecu_diag.calibration import load_calibration  # noqa: E402
from ecu_diag.cli import main  # noqa: E402
from bench.docs import ROAD  # noqa: E402
from bench.structure import StructureError, load_structure  # noqa: E402
from bench.structure.data import DEFAULT, Sensor  # noqa: E402
from bench.structure.model import system_model  # noqa: E402
from bench.structure.road import road_analysis, road_spec, spec_for  # noqa: E402

ROOT = Path(__file__).parent.parent
DYNAMIC = {2: ["T3", "T4"], 3: ["T3", "T4", "T5", "T6", "T7"]}
FOUR = [["a_x_sens", "a_x_sens", "m_sens", "m_sens"], ["a_x_sens", "grade_sens", "m_sens", "m_sens"],
        ["grade_sens", "grade_sens", "m_sens", "m_sens"]]
TWO_GRADES = [["a_x_sens", "a_x_sens"], ["a_x_sens", "grade_sens"], ["grade_sens", "grade_sens"]]


@pytest.fixture(scope="module")
def spec():
    return load_structure()


@pytest.fixture(scope="module")
def result(spec):
    return road_analysis(spec, load_calibration())


@pytest.mark.slow
@pytest.mark.parametrize("system, relations, msos", [(1, 39, 125), (2, 39, 139), (3, 37, 46)])
def test_the_flat_road_with_a_known_mass_gives_what_it_gave(spec, result, system, relations, msos):
    assert spec_for(spec, "known") is spec
    a = result["systems"][str(system)]["known"]
    assert (a["n_relations"], a["n_unknowns"], a["n_msos"]) == (relations, 33, msos)
    assert a["not_detectable"] == [] and a["full_isolability"] and a["tests_full_isolability"]
    assert a["tests_valid"] == list(spec.system(system).tests)
    assert "alpha" in spec.known and "m_init" in spec.parameters and "alpha" not in spec.unknowns


def test_the_road_unknown_moves_slope_and_load_to_the_unknowns(spec):
    road = road_spec(spec)
    assert {"alpha", "m_init", "a_x"} <= set(road.unknowns)
    assert "alpha" not in road.known and "m_init" not in road.parameters
    assert "ch_mass" in [r.id for r in road.relations] and "ch_accel" in [r.id for r in road.relations]
    for n in (1, 2, 3):          # why the toolbox's own sensor placement refuses it
        assert system_model(road, n).model.IsUnderdetermined()


def test_system1_stays_fully_isolable_with_the_road_unknown(result):
    a = result["systems"]["1"]["unknown"]
    assert a["not_detectable"] == [] and a["full_isolability"] and a["tests_full_isolability"]
    assert all(v["is_mso"] for v in a["tests"].values())
    assert a["n_msos"] == 31


@pytest.mark.parametrize("system", [2, 3])
def test_f_em_ki_is_not_detectable_in_systems_2_and_3_with_the_road_unknown(result, system):
    a = result["systems"][str(system)]["unknown"]
    assert a["not_detectable"] == ["f_em_ki"] and not a["full_isolability"]
    for t, v in a["tests"].items():
        if t in DYNAMIC[system]:             # the wheel-torque balance carries the road
            assert not v["is_pso"] and v["needs"] == ["alpha", "m_init"]
        else:
            assert v["is_mso"] and v["needs"] == []
    assert a["tests_valid"] == [t for t in a["tests"] if t not in DYNAMIC[system]]


def test_system3_loses_the_isolation_of_f_em_r_f_pe_and_f_w_gb_sens(result):
    assert result["systems"]["3"]["unknown"]["not_isolable"] == ["{f_em_R, f_pe, f_w_gb_sens}"]
    assert result["systems"]["2"]["unknown"]["not_isolable"] == []


@pytest.mark.parametrize("system", [2, 3])
def test_the_smallest_faulty_road_sets_are_two_grade_and_two_mass_sources(result, system):
    p = result["systems"][str(system)]["placement"]["faulty"]
    assert p["smallest_size"] == 4 and p["smallest_sets"] == FOUR
    threes = [r for r in p["smaller_sets"] if len(r["sensors"]) == 3]
    assert len(threes) == 10 and not any(r["full_isolability"] for r in threes)
    for r in threes:                   # what stays: f_em_ki, undetectable or with a road fault
        one_m = r["sensors"].count("m_sens") == 1
        assert ("{f_em_ki, f_m_sens}" in r["not_isolable"]) == one_m
        assert "f_em_ki" in r["not_detectable"] or any("f_em_ki" in g for g in r["not_isolable"])


@pytest.mark.parametrize("system", [2, 3])
def test_a_fault_free_mass_source_needs_two_grade_sources(result, system):
    p = result["systems"][str(system)]["placement"]["m_est"]
    assert p["beneath"] == ["m_est"] and p["determined_without"]
    assert p["smallest_size"] == 2 and p["smallest_sets"] == TWO_GRADES


def test_system1_needs_no_road_signal(result):
    for p in result["systems"]["1"]["placement"].values():
        assert p["smallest_size"] == 0 and p["smallest_sets"] == [[]]


@pytest.mark.parametrize("system", [1, 2, 3])
def test_the_toolbox_placement_on_each_determined_model_agrees_with_the_search(result, system):
    checks = [t for p in result["systems"][str(system)]["placement"].values() for t in p["toolbox"]]
    assert [t["below"] for t in checks] == [["a_x_sens"], ["grade_sens"], ["m_sens"], []]
    assert all(t["agrees"] and t["toolbox_sets"] for t in checks)


def _with_sensors(spec, number: int, names: list[str]):
    """System ``number`` with the road unknown and the road sensors ``names`` declared as its
    own sensors, a repeated one renamed: the model built from the file, not the search's."""
    road = road_spec(spec)
    sensors, added = dict(road.sensors), []
    for k, name in enumerate(names):
        s = road.sensors[name]
        if name in added:
            s = dataclasses.replace(s, name=f"{name}_{k}", fault=f"{s.fault}_{k}" if s.fault else "")
            sensors[s.name] = s
        added.append(s.name)
    sd = road.system(number)
    monitored = sd.monitored + tuple(n for n in added if sensors[n].fault)
    systems = road.systems | {number: dataclasses.replace(sd, sensors=sd.sensors + tuple(added),
                                                          monitored=monitored)}
    return system_model(dataclasses.replace(road, sensors=sensors, systems=systems), number).model


@pytest.mark.parametrize("system", [2, 3])
@pytest.mark.parametrize("names", FOUR + [["m_est"] + s for s in TWO_GRADES])
def test_each_smallest_set_isolates_every_fault_in_a_model_built_from_the_file(spec, system, names):
    m = _with_sensors(spec, system, names)
    _, not_detectable = m.DetectabilityAnalysis()
    assert not not_detectable and np.array_equal(m.IsolabilityAnalysis(), np.eye(m.nf()))
    assert m.nf() == len(spec.system_faults(system)) + sum(n != "m_est" for n in names)


def test_the_committed_road_results_are_what_the_analysis_gives(result):
    assert json.loads((ROOT / ROAD).read_text()) == json.loads(json.dumps(result))


@pytest.mark.slow
def test_structure_road_unknown_runs_as_a_user_runs_it():
    p = subprocess.run([sys.executable, "-m", "ecu_diag.cli", "structure", "--system", "2", "--road",
                        "unknown"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stderr
    out = p.stdout
    assert "diagnosis system 2 with the road unknown (alpha, m_init unknowns" in out
    assert "MSOs: 31" in out and "NOT f_em_ki" in out
    assert "T3: 29 relations, not a PSO: needs alpha, m_init" in out
    assert "T5:  9 relations, MSO" in out
    assert ("full isolability with 4: {a_x_sens, a_x_sens, m_sens, m_sens} {a_x_sens, grade_sens, "
            "m_sens, m_sens} {grade_sens, grade_sens, m_sens, m_sens}") in out
    assert "agrees with the search" in out and "DIFFERS" not in out


@pytest.mark.parametrize("argv", [["--system", "1", "--road", "flat"], ["--system", "1", "--road", ""],
                                  ["--concepts", "--road", "unknown"]])
def test_a_bad_road_gives_one_line_and_exit_2(argv, capsys):
    assert main(["structure", *argv]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "--road" in err[0] and "Traceback" not in captured.err
    assert captured.out == ""


def test_a_road_sensor_measuring_no_unknown_is_refused(tmp_path):
    bad = tmp_path / "structure.toml"
    bad.write_text(DEFAULT.read_text().replace('measures = "a_x"', 'measures = "a_y"'))
    with pytest.raises(StructureError, match="a_x_sens.*a_y"):
        load_structure(bad)


def test_a_sensor_without_fault_enters_without_one():
    s = Sensor("m_est", "m", "", "", "on board")
    assert s.relation(monitored=True).expr == "m_est - (m)"
