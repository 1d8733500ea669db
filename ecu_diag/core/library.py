"""The C core for a calibration: ``diagnoser(system, calibration, numeric)`` is a C
diagnosis system (binding.CSystem) compiled with that calibration.

The C knows the truck only through its generated ``CORE_CALIBRATION``. The shipped
calibration's libraries are ``out/core`` (``make core``, which the README's set-up runs).
Any other calibration (``--calibration FILE``, or an evaluation study's robust/nominal
switch) gets libraries of its own: its generated files are written to
``out/core/cal-<hash>/generated`` (the hash of its calibration.c, so a library is never
used with another calibration's numbers) and built there by ``make core`` with
``CORE_GEN`` and ``CORE_OUT``. Each process runs ``make core`` for the directory it loads
once, under a lock (a no-op when the library is newer than the sources, the generated
files and the headers), so a library is never older than the C it comes from and
parallel workers never build one twice. Building needs the source checkout's Makefile,
make and gcc; without them an existing library is used as it is, and a missing one is an
error of one line.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
import subprocess
from pathlib import Path

from ecu_diag.core import CORES, NUMERIC
from ecu_diag.core.binding import LIBRARIES, Core, CoreNotBuilt
from ecu_diag.core.generate import GENERATED, render

ROOT = Path(__file__).resolve().parents[2]


def _error(p: subprocess.CompletedProcess) -> str:
    """The line that says why make failed: the last that is not make's own."""
    lines = [ln for ln in (p.stdout + "\n" + p.stderr).splitlines()
             if ln.strip() and not ln.startswith("make")]
    return lines[-1] if lines else f"make exited with status {p.returncode}"


def _prepare(directory: Path, files: dict[str, str] | None, numeric: str) -> None:
    """``make core`` for directory, under its lock (nothing to do when it is up to date):
    with ``files`` (another calibration's generated files) written into
    directory/generated first, else the shipped generated files. Without the checkout's
    Makefile or make, an existing library is used as it is."""
    library = directory / f"libcore_{numeric}.so"
    if not (ROOT / "Makefile").is_file() or shutil.which("make") is None:
        if library.is_file():
            return
        raise CoreNotBuilt(f"{library} is not built, and building it needs the source "
                           f"checkout's Makefile and make (apt-get install make gcc)")
    directory.mkdir(parents=True, exist_ok=True)
    args = ["make", "--no-print-directory", "-s", "core", f"CORE_OUT={directory}"]
    with open(directory / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if files is not None:
            gen = directory / "generated"
            gen.mkdir(exist_ok=True)
            for name, text in files.items():
                if not (gen / name).is_file() or (gen / name).read_text() != text:
                    (gen / name).write_text(text)
            args.append(f"CORE_GEN={gen}")
        env = {k: v for k, v in os.environ.items()
               if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
        try:
            p = subprocess.run(args, cwd=ROOT, env=env, capture_output=True, text=True,
                               timeout=600)
        except subprocess.TimeoutExpired:
            raise CoreNotBuilt(f"building the C core in {directory} took more than 600 s") from None
        if p.returncode != 0:
            raise CoreNotBuilt(f"building the C core in {directory} failed: {_error(p)}")


_cores: dict[tuple[str, str], Core] = {}       # each calibration's library, once a process


def core_for(calibration: dict, numeric: str = "double") -> Core:
    """The host library of ``numeric`` built with ``calibration`` (a load_calibration
    result), built or brought up to date first."""
    key = (json.dumps(calibration, sort_keys=True, default=str), numeric)
    if key not in _cores:
        files = render(calibration)
        source = files["calibration.c"]
        shipped = GENERATED / "calibration.c"
        if shipped.is_file() and shipped.read_text() == source:
            directory, own = LIBRARIES, None
        else:
            directory = LIBRARIES / f"cal-{hashlib.sha256(source.encode()).hexdigest()[:12]}"
            own = files
        _prepare(directory, own, numeric)
        _cores[key] = Core(numeric, directory, calibration)
    return _cores[key]


def diagnoser(system: int, calibration: dict, core: str):
    """Diagnosis system ``system`` on ``core`` for ecu.Ecu's ``diagnoser``: None for
    "python" (the Ecu's own Python system), the C core's for "c" and "c-float"."""
    if core == "python":
        return None
    if core not in NUMERIC:
        raise ValueError(f"core: expected one of {', '.join(CORES)}, got {core!r}")
    return getattr(core_for(calibration, NUMERIC[core]), f"system{system}")()


def com(calibration: dict, core: str):
    """ECU Com on ``core`` for ecu.Ecu's ``com``: None for "python" (the Ecu's own Python
    Com), src/com.c of the library of diagnoser's for "c" and "c-float", so that the whole
    receive-to-diagnosis path runs in C. Its ticks are the Python Com's (the double build's
    bit for bit, tests/test_core_com.py)."""
    if core == "python":
        return None
    if core not in NUMERIC:
        raise ValueError(f"core: expected one of {', '.join(CORES)}, got {core!r}")
    return core_for(calibration, NUMERIC[core]).com(calibration["com"]["timeout_ticks"])


def ecu(db, calibration: dict, system: int, core: str, nvm=None):
    """An ecu.Ecu whose Com, diagnosis system and status, candidates and health frames
    run on ``core``: Com receives and the C core packs (src/com_tx.c) what it holds;
    the event memory (kept in ``nvm``, an ecu_diag.nvm.Nvm, if given) and DM1 stay in
    Python. On "python", the Python's own Ecu."""
    from ecu_diag.ecu import Ecu
    if core == "python":
        return Ecu(db, calibration, system, nvm=nvm)
    c_system, c_com = diagnoser(system, calibration, core), com(calibration, core)
    return Ecu(db, calibration, system, diagnoser=c_system, com=c_com,
               packed={**c_system.packers(), **c_com.packers()}, nvm=nvm)
