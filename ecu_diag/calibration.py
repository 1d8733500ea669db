"""The ECU's calibration file: values stripped of units and sources."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from ecu_diag.calibration_schema import Invalid, check

DEFAULT = resources.files("ecu_diag") / "data" / "calibration.toml"


class CalibrationError(ValueError):
    """The calibration file is missing or malformed; the message names the file and key."""


def _read(path: Path | None) -> tuple[str, dict]:
    where = str(path) if path else "ecu_diag/data/calibration.toml"
    try:
        text = Path(path).read_text() if path else DEFAULT.read_text()
        return where, tomllib.loads(text)
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise CalibrationError(f"{where}: {exc}") from None
    except RecursionError:
        raise CalibrationError(f"{where}: not valid TOML: nested too deep") from None


def residual_units(path: Path | None = None) -> dict[int, dict[str, str]]:
    """{system: {test: the unit of its residual}}: the unit of the test's nu (a road
    test's nu_road)."""
    return {int(name[len("system"):]): {t: v.get("nu", v.get("nu_road"))["unit"]
                                        for t, v in s["tests"].items()}
            for name, s in _read(path)[1].items() if name.startswith("system")}


def load_calibration(path: Path | None = None) -> dict[str, Any]:
    where, raw = _read(path)

    def strip(x):
        if isinstance(x, dict) and "value" in x and "unit" in x:
            return x["value"]
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items()}
        return x
    cal = strip(raw)
    try:
        check(cal)
    except Invalid as exc:
        raise CalibrationError(f"{where}: {exc}") from None
    return cal
