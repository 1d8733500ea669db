"""The C core for a calibration: ``diagnoser(system, calibration, numeric)`` is a C
diagnosis system (binding.CSystem) compiled with that calibration.

The C knows the truck only through its generated ``CORE_CALIBRATION``. The shipped
calibration's libraries are ``out/core`` (``make core``, which the README's set-up runs).
Any other calibration (``--calibration FILE``, or an evaluation study's robust/nominal
switch) gets libraries of its own: its generated files are written to
``out/core/cal-<hash>/generated`` (the hash of its calibration.c, so a library is never
used with another calibration's numbers) and built there by ``make core`` with
``CORE_GEN`` and ``CORE_OUT``, once; a lock keeps parallel workers from building one
twice. Building needs the source checkout's Makefile and gcc; without them the error says
so in one line.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import subprocess
from pathlib import Path

from ecu_diag.core import NUMERIC
from ecu_diag.core.binding import LIBRARIES, Core, CoreNotBuilt
from ecu_diag.core.generate import GENERATED, render

ROOT = Path(__file__).resolve().parents[2]


def _build(files: dict[str, str], directory: Path) -> None:
    """Write ``files`` into directory/generated and build its libraries there."""
    if not (ROOT / "Makefile").is_file():
        raise CoreNotBuilt(f"the C core for this calibration is built from the source "
                           f"checkout's Makefile, which {ROOT} does not have")
    directory.mkdir(parents=True, exist_ok=True)
    with open(directory / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        gen = directory / "generated"
        gen.mkdir(exist_ok=True)
        for name, text in files.items():
            if not (gen / name).is_file() or (gen / name).read_text() != text:
                (gen / name).write_text(text)
        env = {k: v for k, v in os.environ.items()
               if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
        try:
            p = subprocess.run(["make", "--no-print-directory", "-s", "core", f"CORE_GEN={gen}",
                                f"CORE_OUT={directory}"], cwd=ROOT, env=env,
                               capture_output=True, text=True, timeout=600)
        except FileNotFoundError:
            raise CoreNotBuilt("building the C core for this calibration needs make: "
                               "apt-get install make gcc") from None
        if p.returncode != 0:
            last = (p.stdout + p.stderr).strip().splitlines()[-1:] or ["no output"]
            raise CoreNotBuilt(f"building the C core for this calibration in {directory} "
                               f"failed: {last[0]}")


def core_for(calibration: dict, numeric: str = "double") -> Core:
    """The host library of ``numeric`` built with ``calibration`` (a load_calibration
    result), built first where needed."""
    files = render(calibration)
    source = files["calibration.c"]
    shipped = GENERATED / "calibration.c"
    if shipped.is_file() and shipped.read_text() == source:
        return _load(LIBRARIES, numeric, source, calibration)
    directory = LIBRARIES / f"cal-{hashlib.sha256(source.encode()).hexdigest()[:12]}"
    if not (directory / f"libcore_{numeric}.so").is_file():
        _build(files, directory)
    return _load(directory, numeric, source, calibration)


_loaded: dict[tuple[Path, str, str], Core] = {}      # each library is loaded once a process


def _load(directory: Path, numeric: str, source: str, calibration: dict) -> Core:
    key = (directory, numeric, source)
    if key not in _loaded:
        _loaded[key] = Core(numeric, directory, calibration)
    return _loaded[key]


def diagnoser(system: int, calibration: dict, core: str):
    """Diagnosis system ``system`` on ``core`` ("c" or "c-float"), for ecu.Ecu."""
    if core not in NUMERIC:
        raise ValueError(f"core: expected one of {', '.join(NUMERIC)}, got {core!r}")
    return getattr(core_for(calibration, NUMERIC[core]), f"system{system}")()
