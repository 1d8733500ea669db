"""The C core's build: the generated files are what the generator writes from the DBC and
the calibration, a changed calibration is caught, the generated CORE_CALIBRATION holds
the Python's numbers, both numeric types build without a warning under the strict flags,
cppcheck finds nothing, and the C self-test passes."""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from ecu_diag.calibration import DEFAULT, load_calibration
from ecu_diag.core import generate
from ecu_diag.core.binding import Core, CoreNotBuilt
from ecu_diag.core.calibration_c import build
from ecu_diag.core.cstruct import REAL, Struct
from truckbus.dbc import load_database

ROOT = Path(__file__).parent.parent


def _make(*args: str) -> subprocess.CompletedProcess:
    # a make of our own, not a job of a make that runs these tests
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    return subprocess.run(["make", "--no-print-directory", "-s", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)


def _calibration_with(tmp_path: Path, old: str, new: str) -> Path:
    text = DEFAULT.read_text()
    assert text.count(old) == 1
    path = tmp_path / "calibration.toml"
    path.write_text(text.replace(old, new))
    return path


def test_the_committed_generated_files_are_what_the_generator_writes():
    p = subprocess.run([sys.executable, "-m", "ecu_diag.core.generate", "--check"], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr


def test_a_changed_calibration_number_makes_calibration_c_stale(tmp_path, capsys):
    out = tmp_path / "generated"
    shutil.copytree(generate.GENERATED, out)
    cal = _calibration_with(tmp_path, "R_em = { value = 0.2,", "R_em = { value = 0.21,")
    assert generate.main(["--check", "--calibration", str(cal), "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "calibration.c is stale" in err[0], err
    assert "truck.c" not in err[0] and "calibration.h" not in err[0]
    assert generate.main(["--calibration", str(cal), "--out", str(out)]) == 0
    assert "REAL_C(0.21)" in (out / "calibration.c").read_text()
    assert generate.main(["--check", "--calibration", str(cal), "--out", str(out)]) == 0


def test_a_calibration_load_calibration_refuses_is_refused_with_its_message(tmp_path, capsys):
    cal = _calibration_with(tmp_path, "R_em = { value = 0.2,", "R_em = { value = 0.0,")
    assert generate.main(["--calibration", str(cal), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].endswith("model.R_em: must be > 0, got 0.0"), err
    assert not (tmp_path / "out").exists()


def test_a_system_without_the_thresholds_it_runs_with_is_refused(tmp_path, capsys):
    # System 3's T7 without J_robust: the robust system runs with nu_robust and J_robust
    cal = _calibration_with(tmp_path, "J_robust = { value = 4.17538e+06,",
                            "J_nominal = { value = 4.17538e+06,")
    assert generate.main(["--check", "--calibration", str(cal)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "system3 tests T7 have no nu_robust and J_robust" in err[0], err


def _same(t: Struct, c, value, as_real, where: str) -> None:
    """Every member of the ctypes structure ``c`` equals ``value`` (as_real: what the
    build's real_t makes of a double)."""
    for f in t.fields:
        got, want = getattr(c, f.name), value[f.name]
        if f.dim is None:
            got, want = [got], [want]
        for i, w in enumerate(want):
            key = f"{where}.{f.name}" + (f"[{i}]" if f.dim else "")
            if isinstance(f.type, Struct):
                _same(f.type, got[i], w, as_real, key)
            elif f.type is REAL:
                assert got[i] == as_real(w), f"{key}: C {got[i]!r}, Python {w!r}"
            elif isinstance(w, str):
                assert got[i].decode() == w, key
            else:
                assert got[i] == w, f"{key}: C {got[i]!r}, Python {w!r}"


@pytest.fixture(scope="module")
def built():
    p = _make("core")
    assert p.returncode == 0, p.stdout + p.stderr


@pytest.mark.parametrize("numeric", ["double", "float"])
def test_core_calibration_holds_the_pythons_numbers(built, numeric):
    """double: bit for bit; float: each double rounded to the nearest float."""
    layout, value = build(load_calibration(), load_database())
    as_real = float if numeric == "double" else (lambda x: struct.unpack("f", struct.pack("f", x))[0])
    _same(layout, Core(numeric).calibration, value, as_real, "CORE_CALIBRATION")


def test_a_missing_library_says_to_run_make_core(tmp_path):
    with pytest.raises(CoreNotBuilt, match="run make core$"):
        Core("double", directory=tmp_path)


@pytest.mark.slow
def test_both_numeric_types_build_without_a_warning_under_the_strict_flags(tmp_path):
    dry = _make("-n", "core", f"CORE_OUT={tmp_path}")
    for flag in ("-std=c99", "-Wall", "-Wextra", "-Wconversion", "-Werror", "-DCORE_FLOAT32"):
        assert flag in dry.stdout, dry.stdout
    p = _make("core", f"CORE_OUT={tmp_path}")
    assert p.returncode == 0 and p.stderr == "", p.stdout + p.stderr
    assert (tmp_path / "libcore_double.so").is_file() and (tmp_path / "libcore_float.so").is_file()


def test_a_missing_compiler_is_named_with_its_package(tmp_path):
    p = _make("core", f"CORE_OUT={tmp_path}", "CORE_CC=no-such-cc")
    assert p.returncode != 0
    assert p.stdout.strip() == "no-such-cc not found: apt-get install gcc", p.stdout


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("cppcheck") is None,
                    reason="cppcheck is not installed here (.ci/run installs it)")
def test_cppcheck_finds_nothing_in_the_core():
    p = _make("core-check")
    assert p.returncode == 0 and p.stdout.strip() == "" and p.stderr.strip() == "", p.stdout + p.stderr


@pytest.mark.slow
def test_the_c_self_test_passes_for_both_numeric_types(tmp_path):
    p = _make("core-selftest", f"CORE_OUT={tmp_path}")
    assert p.returncode == 0, p.stdout + p.stderr
    lines = p.stdout.strip().splitlines()
    assert len(lines) == 2 and all(ln.endswith(", 0 failed") for ln in lines), lines
