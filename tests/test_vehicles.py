"""Vehicles as data: every shipped vehicle drives FTP75 and EUDC with a closed energy
balance and a converged step; a vehicle file that names an unknown model, a model of
another family or one its concept cannot connect is refused with one line; swapping one
family's model changes the run only through that family."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from plant_sim.cli import main
from plant_sim.energy import energy_balance
from plant_sim.params import ParameterError
from plant_sim.scenario import ScenarioError, build
from plant_sim.simulator import Simulator
from plant_sim.vehicle import load_vehicle, shipped

EXAMPLES = ("truck", "truck_mild1", "city_bus_series", "truck_rint1_scalable2")


def drive(cycle: str, vehicle: str | dict, **overrides):
    table = {"file": vehicle} if isinstance(vehicle, str) else dict(vehicle)
    table.update(overrides)
    return Simulator(build("test", {"cycle": cycle, "seed": 1, "vehicle": table})).run()


def test_the_examples_are_shipped():
    assert set(EXAMPLES) <= set(shipped())


@pytest.mark.slow
@pytest.mark.parametrize("cycle", ["ftp75", "eudc"])
@pytest.mark.parametrize("vehicle", EXAMPLES)
def test_example_vehicle_closes_its_energy_balance_and_converges_in_the_step(vehicle, cycle):
    sim = Simulator(build("test", {"cycle": cycle, "seed": 1, "vehicle": vehicle}))
    r = sim.run()
    n = int(load_vehicle(vehicle)["solver"]["substeps"].value)
    fine = drive(cycle, vehicle, solver={"substeps": 2 * n})
    for run in (r, fine):
        assert run["time_s"][-1] == pytest.approx(run.scenario.cycle.duration_s, abs=0.02)
        assert abs(energy_balance(run.energy, *run.kinetic_energy)["relative_error"]) < 0.001
        e = (run["v"] - run["v_ref"]) * 3.6                        # it drove the cycle
        assert np.sqrt(np.mean(e * e)) < 2.5 and np.abs(e).max() < 15.0
    fuel, fuel_fine = r["fuel_used"][-1], fine["fuel_used"][-1]
    soc, soc_fine = r["SoC"][-1], fine["SoC"][-1]
    assert fuel > 0
    # the buffer's booked chemical energy is what its SoC trajectory implies: the
    # electrical side of the balance checked on its own, not only as a difference
    bat, every = sim.vehicle.buffer, 4                                # a tick in four
    q_k, T_k = r["SoC"][::every], r["T_batt"][::every]
    per_soc = np.array([bat.chemical_power(q, t, 1.0) / -bat.d_soc(q, t, 1.0)
                        for q, t in zip(q_k, T_k)])                     # [J per unit SoC]
    from_soc = float(np.sum(0.5 * (per_soc[1:] + per_soc[:-1]) * -np.diff(q_k)))
    assert abs(r.energy["chem"] - from_soc) < 1e-4 * r.energy["fuel"]
    assert abs(fuel_fine - fuel) / fuel < 0.005
    assert abs(soc_fine - soc) / soc < 0.005


def _vehicle(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "v.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("text, message", [
    ('extends = "truck"\n[engine]\nmodel = "engine_v8"\n', "engine.model: unknown model 'engine_v8'"),
    ('extends = "truck"\n[electricmotor]\nmodel = "engine_scalable1"\n',
     "electricmotor.model: 'engine_scalable1' is not a electricmotor model"),
    ('extends = "truck"\n[generator]\nmodel = "generator_quasistatic1_std"\n',
     "[generator]: concept_parallel_mild2_std has no generator"),
    ('extends = "truck"\n[concept]\nmodel = "concept_series1_std"\n',
     "[clutch]: concept_series1_std has no clutch"),
    ('extends = "truck"\n[concept]\nmodel = "concept_parallel_mild3"\n',
     "concept.model: unknown concept 'concept_parallel_mild3'"),
    ('extends = "truck"\ncomponents = ["buffer_rint9"]\n', "unknown component 'buffer_rint9'"),
    ('extends = "v.toml"\n', "extends: the vehicle extends itself"),
    ('extends = "nowhere.toml"\n', "no vehicle"),
    ('[concept]\nmodel = "concept_parallel_mild2_std"\n', "[solver] missing"),
    ('extends = "truck"\n[buffer]\nmodel = "buffer_rint1"\n',
     "[buffer]: buffer_rint1 needs T_table: missing"),
])
def test_a_bad_vehicle_is_refused_with_one_line_naming_it(tmp_path, text, message):
    path = _vehicle(tmp_path, text)
    with pytest.raises(ParameterError) as exc:
        load_vehicle(path)
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_plant_sim_refuses_a_bad_vehicle_without_a_traceback(tmp_path, capsys):
    path = _vehicle(tmp_path, 'extends = "truck"\n[engine]\nmodel = "engine_v8"\n')
    assert main(["run", "--cycle", "eudc", "--vehicle", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "engine.model: unknown model 'engine_v8'" in err


def test_a_scenario_names_its_vehicle_and_overrides_it(tmp_path):
    sc = build("s", {"cycle": "eudc", "vehicle": "truck_mild1"})
    assert sc.parameters()["concept"]["model"] == "concept_parallel_mild1_std"
    sc = build("s", {"cycle": "eudc", "vehicle": {"file": "city_bus_series",
                                                  "chassis": {"m_init": 18000.0}}})
    p = sc.parameters()
    assert p["concept"]["model"] == "concept_series1_std" and p["chassis"]["m_init"] == 18000.0
    with pytest.raises(ScenarioError, match="vehicle.file: expected a vehicle name"):
        build("s", {"cycle": "eudc", "vehicle": {"file": 3}})


def test_a_swapped_model_keeps_none_of_the_old_ones_parameters():
    """buffer_rint1 over the truck's buffer_simple2: simple2's R_i goes, so a scenario
    cannot override it to no effect."""
    assert "R_i" in load_vehicle("truck")["buffer"]
    assert "R_i" not in load_vehicle("truck_rint1_scalable2")["buffer"]
    with pytest.raises(ScenarioError, match="buffer.R_i: unknown parameter"):
        build("s", {"cycle": "eudc", "vehicle": {"file": "truck_rint1_scalable2",
                                                 "buffer": {"R_i": 0.004}}})


def test_a_component_is_merged_over_the_base_section():
    truck, swapped = load_vehicle("truck"), load_vehicle("truck_rint1_scalable2")
    assert swapped["engine"]["model"] == "engine_scalable2"
    assert swapped["engine"]["c1"].value == 0.24 and swapped["engine"]["c2"].value == 0.882
    assert swapped["engine"]["bore"] == truck["engine"]["bore"]      # inherited
    assert swapped["buffer"]["model"] == "buffer_rint1"
    assert swapped["gearbox"] == truck["gearbox"]


@pytest.mark.slow
def test_swapping_one_model_changes_the_run_only_through_its_family(tmp_path):
    """chassis_simple2 (C_r1 = 0) gives chassis_simple4's road loads on a flat road, up to
    rounding: the law T_roll = k_roll w_w saturated at m g C_r r_w, and the same drag.
    Where the swapped model's outputs agree, every signal of every other family agrees
    over a whole FTP75. On a grade, simple2's rolling resistance takes cos(slope) and
    simple4's does not: only then do the runs part."""
    path = _vehicle(tmp_path, 'extends = "truck"\ncomponents = ["chassis_simple2"]\n')
    truck = Simulator(build("t", {"cycle": "ftp75", "seed": 1})).run()
    other = Simulator(build("t", {"cycle": "ftp75", "seed": 1, "vehicle": str(path)})).run()
    scale = np.abs(truck.data).max(axis=0) + 1e-9
    assert (np.abs(truck.data - other.data).max(axis=0) / scale).max() < 1e-9
    hill = {"cycle": "eudc", "seed": 1, "road": {"distance_m": [0.0, 500.0],
                                                 "grade_percent": [0.0, 6.0]}}
    a = Simulator(build("t", hill)).run()
    b = Simulator(build("t", {**hill, "vehicle": str(path)})).run()
    assert abs(b["fuel_used"][-1] / a["fuel_used"][-1] - 1.0) > 1e-5


# -- diagnosis and the concepts ------------------------------------------------------------

def test_each_system_says_which_concepts_it_applies_to():
    from ecu_diag.calibration import load_calibration
    from ecu_diag.pairing import applies
    cal = load_calibration()
    assert all(applies(cal, n, "concept_parallel_mild2_std") for n in (1, 2, 3))
    assert not any(applies(cal, n, "concept_series1_std") for n in (1, 2, 3))
    assert [applies(cal, n, "concept_parallel_mild1_std") for n in (1, 2, 3)] == [False, False, True]


@pytest.mark.parametrize("vehicle, concept", [("truck", "concept_parallel_mild2_std"),
                                              ("truck_rint1_scalable2", "concept_parallel_mild2_std"),
                                              ("truck_mild1", "concept_parallel_mild1_std"),
                                              ("city_bus_series", "concept_series1_std")])
def test_the_ecu_reads_a_vehicles_concept_without_the_plant(vehicle, concept):
    from ecu_diag.pairing import vehicle_concept
    assert vehicle_concept(vehicle) == concept == load_vehicle(vehicle)["concept"]["model"]


def test_ecu_diag_refuses_a_system_on_a_vehicle_it_does_not_apply_to(tmp_path, capsys):
    from ecu_diag.cli import main as ecu_main
    log = tmp_path / "empty.log"
    log.write_text("")
    assert ecu_main(["replay", str(log), "--system", "1", "--vehicle", "city_bus_series"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "diagnosis system 1 applies to concept_parallel_mild2_std, not to this vehicle's " \
           "concept_series1_std" in err


@pytest.mark.slow
def test_the_evaluation_marks_a_system_on_another_concept_not_applicable():
    from bench.plan import Job
    from bench.runner import run_job
    from ecu_diag.calibration import load_calibration
    job = Job("s", [1, 3], {"name": "mild1", "cycle": "eudc", "seed": 7, "duration_s": 60.0,
                            "vehicle": "truck_mild1"}, ".")
    rows = run_job(job, load_calibration())["rows"]
    by = {r["system"]: r for r in rows}
    assert by[1]["applicable"] is False and "false_alarm" not in by[1]
    assert by[3]["applicable"] is True and by[3]["false_alarm"] is False
    assert by[3]["concept"] == "concept_parallel_mild1_std"


def test_structure_compares_the_concepts():
    pytest.importorskip("faultdiagnosistoolbox")
    from bench.structure import load_structure
    from bench.structure.concepts import compare, load_concepts
    result = compare(load_structure(), load_concepts())
    assert list(result) == ["concept_parallel_mild2_std", "concept_parallel_mild1_std",
                            "concept_series1_std"]
    truck = result["concept_parallel_mild2_std"]["systems"]
    assert [truck[n]["n_msos"] for n in "123"] == [125, 139, 46]    # docs/structure.md
    series = result["concept_series1_std"]["systems"]["1"]
    assert series["n_relations"] == truck["1"]["n_relations"] - 10 + 8   # no gearbox, a genset
    for concept in result.values():
        for a in concept["systems"].values():
            assert a["not_detectable"] == [] and a["full_isolability"]


def test_a_fault_the_vehicles_model_has_no_parameter_for_is_refused(tmp_path):
    path = _vehicle(tmp_path, 'extends = "truck"\ncomponents = ["electricmotor_pmsm1"]\n')
    sc = build("s", {"cycle": "eudc", "vehicle": str(path),
                     "faults": [{"name": "f_em_ki", "start_s": 10.0, "magnitude": 0.5}]})
    with pytest.raises(ScenarioError, match="fault f_em_ki sets k_i, and the vehicle's "
                                            "electricmotor_pmsm1 has no such parameter"):
        Simulator(sc)


@pytest.mark.slow
@pytest.mark.parametrize("vehicle", ["city_bus_series", "truck_mild1"])
def test_plot_shows_each_concept(tmp_path, vehicle):
    png = tmp_path / "run.png"
    assert main(["run", "--cycle", "eudc", "--duration", "30", "--vehicle", vehicle,
                 "--plot", str(png), "--quiet"]) == 0
    assert png.stat().st_size > 20_000


@pytest.mark.slow
def test_an_evaluation_plan_runs_a_scenario_that_names_its_vehicle(tmp_path):
    from bench.plan import expand, simple_study
    from bench.runner import run_job
    from ecu_diag.calibration import load_calibration
    for i, vehicle in enumerate(('"truck_mild1"', '{ file = "truck_mild1" }')):
        path = tmp_path / f"s{i}.toml"
        path.write_text(f'cycle = "eudc"\nduration_s = 20.0\nvehicle = {vehicle}\n')
        study = simple_study([1, 3], [path], [7], vehicle={"chassis": {"m_init": 39000.0}})
        (job,) = expand(study, "digest")
        assert job.build().parameters()["chassis"]["m_init"] == 39000.0
        rows = {r["system"]: r for r in run_job(job, load_calibration())["rows"]}
        assert not rows[1]["applicable"] and rows[3]["applicable"]


def test_the_plant_and_the_ecu_find_the_same_vehicle_through_extends(tmp_path, monkeypatch):
    from ecu_diag.pairing import vehicle_concept
    (tmp_path / "base").mkdir()
    (tmp_path / "base" / "bus.toml").write_text('extends = "city_bus_series"\n')
    (tmp_path / "mine.toml").write_text('extends = "base/bus.toml"\n'
                                        '[chassis]\nm_init = { value = 16000.0, unit = "kg", '
                                        'source = "test" }\n')
    monkeypatch.chdir(Path("/"))            # relative to the file, not to the folder we run in
    path = str(tmp_path / "mine.toml")
    assert load_vehicle(path)["chassis"]["m_init"].value == 16000.0
    assert vehicle_concept(path) == load_vehicle(path)["concept"]["model"] == "concept_series1_std"
