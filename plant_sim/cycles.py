"""Drive cycles: FTP75, EUDC and user CSV files, as reference speed and slope over time."""

from __future__ import annotations

import csv
import functools
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from plant_sim.params import DATA

BUILTIN = ("ftp75", "eudc")
UDDS_DURATION_S = 1369.0   # docs/readings.md: UDDS is 1369 s of driving
FTP75_REPEAT_S = 505.0     # docs/readings.md: FTP75 repeats the first 505 s
# The longest run the plant takes [s]: a driver's day at the wheel, 10 h (EU Regulation
# 561/2006, art. 6: daily driving time at most 9 h, twice a week 10 h). Its traces at 80 Hz
# are some 1.2 GB; a cycle or repeat beyond it is refused before anything is allocated.
MAX_DURATION_S = 36_000.0
# The steepest grade [%] a cycle or a scenario's [road] may hold: beyond the steepest
# public roads (some 35 %) only in a few places, and a 40 t truck's limit well before
MAX_GRADE_PERCENT = 30.0
MAX_SLOPE_RAD = math.atan(MAX_GRADE_PERCENT / 100.0)


class CycleError(ValueError):
    """A cycle name or file is malformed; the message says where and what."""


@dataclass(frozen=True)
class Cycle:
    name: str
    time_s: np.ndarray
    speed_mps: np.ndarray
    slope_rad: np.ndarray
    source: str | None = None       # the file of a CSV cycle, for messages
    lines: tuple[int, ...] = ()     # its line of each point

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1])

    @property
    def distance_km(self) -> float:
        return float(np.trapezoid(self.speed_mps, self.time_s)) / 1000.0

    def sample(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Reference speed [m/s] and slope [rad] at the times ``t_s``, linearly interpolated."""
        return (np.interp(t_s, self.time_s, self.speed_mps),
                np.interp(t_s, self.time_s, self.slope_rad))


def load_cycle(spec: str, base_dir: Path | None = None) -> Cycle:
    """``ftp75``, ``eudc``, or the path of a CSV file (relative to ``base_dir``)."""
    if spec.lower() == "ftp75":
        return ftp75()
    if spec.lower() == "eudc":
        return eudc()
    path = Path(spec)
    if base_dir is not None and not path.is_absolute():
        path = base_dir / path
    if path.suffix.lower() != ".csv":
        raise CycleError(f"unknown cycle {spec!r}: expected one of {', '.join(BUILTIN)} "
                         "or a .csv file with columns time_s, speed_kmh[, slope_percent|slope_rad]")
    return read_csv_cycle(path)


@functools.cache
def _udds() -> tuple[np.ndarray, np.ndarray]:
    """The UDDS's times and speeds, read once a process (ftp75 makes its own arrays)."""
    with (DATA / "cycles" / "udds.csv").open() as f:
        rows = list(csv.DictReader(f))
    return (np.array([float(r["cycSecs"]) for r in rows]),
            np.array([float(r["cycMps"]) for r in rows]))


def ftp75() -> Cycle:
    t, v = _udds()
    keep = t <= UDDS_DURATION_S
    t, v = t[keep], v[keep]
    rep = (t > 0) & (t <= FTP75_REPEAT_S)
    time = np.concatenate([t, UDDS_DURATION_S + t[rep]])
    speed = np.concatenate([v, v[rep]])
    return Cycle("ftp75", time, speed, np.zeros_like(time))


def eudc() -> Cycle:
    modes = tomllib.loads((DATA / "cycles" / "eudc.toml").read_text())["modes"]
    time, speed = [0.0], [0.0]
    for mode in modes:
        time.append(time[-1] + float(mode["duration_s"]))
        speed.append(float(mode["end_speed_kmh"]) / 3.6)
    t = np.array(time)
    return Cycle("eudc", t, np.array(speed), np.zeros_like(t))


def read_csv_cycle(path: Path) -> Cycle:
    if not path.is_file():
        raise CycleError(f"{path}: no such cycle file")
    try:
        return _read_csv_cycle(path)
    except UnicodeDecodeError as exc:
        raise CycleError(f"{path}: not a UTF-8 text file (byte 0x{exc.object[exc.start]:02x} at "
                         f"offset {exc.start} of a block)") from None


def _read_csv_cycle(path: Path) -> Cycle:
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        try:
            header = next(reader, None)
        except csv.Error as exc:
            raise CycleError(f"{path}:1: {exc}") from None
        if header is None:
            raise CycleError(f"{path}: empty file; expected a header time_s,speed_kmh")
        cols = [h.strip() for h in header]
        for need in ("time_s", "speed_kmh"):
            if need not in cols:
                raise CycleError(f"{path}:1: missing column {need!r} (header: {','.join(cols)})")
        slope_col = next((c for c in ("slope_percent", "slope_rad") if c in cols), None)
        unknown = set(cols) - {"time_s", "speed_kmh", "slope_percent", "slope_rad"}
        if unknown:
            raise CycleError(f"{path}:1: unknown column(s) {', '.join(sorted(unknown))}; "
                             "expected time_s, speed_kmh and optionally slope_percent or slope_rad")
        t, v, a, lines = [], [], [], []
        rows = iter(reader)
        while True:
            lineno = reader.line_num + 1
            try:
                row = next(rows, None)
            except csv.Error as exc:
                raise CycleError(f"{path}:{lineno}: {exc}") from None
            if row is None:
                break
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) != len(cols):
                raise CycleError(f"{path}:{lineno}: expected {len(cols)} fields, got {len(row)}")
            rec = dict(zip(cols, row))
            try:
                ti, vi = float(rec["time_s"]), float(rec["speed_kmh"])
                ai = float(rec[slope_col]) if slope_col else 0.0
            except ValueError:
                raise CycleError(f"{path}:{lineno}: not a number in {row!r}") from None
            if not all(map(math.isfinite, (ti, vi, ai))):
                raise CycleError(f"{path}:{lineno}: values must be finite, got {row!r}")
            if vi < 0:
                raise CycleError(f"{path}:{lineno}: speed_kmh must be >= 0, got {vi}")
            if t and ti <= t[-1]:
                raise CycleError(f"{path}:{lineno}: time_s must increase, got {ti} after {t[-1]}")
            if ti > MAX_DURATION_S:
                raise CycleError(f"{path}:{lineno}: time_s {ti:g} beyond the longest run, "
                                 f"{MAX_DURATION_S:g} s")
            limit = MAX_GRADE_PERCENT if slope_col == "slope_percent" else MAX_SLOPE_RAD
            if abs(ai) > limit:
                raise CycleError(f"{path}:{lineno}: {slope_col} {ai:g} beyond +-{limit:.4g} "
                                 f"(grades up to {MAX_GRADE_PERCENT:g} %)")
            t.append(ti)
            lines.append(lineno)
            v.append(vi / 3.6)
            a.append(math.atan(ai / 100.0) if slope_col == "slope_percent" else ai)
    if len(t) < 2:
        raise CycleError(f"{path}: needs at least two rows of data")
    if t[0] != 0.0:
        raise CycleError(f"{path}:2: time_s must start at 0, got {t[0]}")
    return Cycle(path.stem, np.array(t), np.array(v), np.array(a), str(path), tuple(lines))


def repeated(cycle: Cycle, n: int) -> Cycle:
    """``cycle`` driven ``n`` times back to back: copy i is shifted by i * duration and the
    point where two copies join is kept once (the end of one copy, which must agree in
    speed and slope with the start of the next). ``n == 1`` gives ``cycle`` itself."""
    if n < 1:
        raise CycleError(f"cannot repeat a cycle {n} times; expected a whole number >= 1")
    if n == 1:
        return cycle
    if n * cycle.duration_s > MAX_DURATION_S:
        raise CycleError(f"{n} x {cycle.duration_s:g} s of cycle {cycle.name} is beyond the longest "
                         f"run, {MAX_DURATION_S:g} s")
    for what, x, unit in (("speed", cycle.speed_mps * 3.6, "km/h"),
                          ("slope", cycle.slope_rad, "rad")):
        if x[-1] != x[0]:
            raise CycleError(f"cycle {cycle.name} ends at {what} {x[-1]:g} {unit} but starts at "
                             f"{x[0]:g} {unit}; only a cycle that ends as it starts can be repeated")
    tail = slice(1, None)
    time = np.concatenate([cycle.time_s] + [i * cycle.duration_s + cycle.time_s[tail]
                                            for i in range(1, n)])
    speed = np.concatenate([cycle.speed_mps] + [cycle.speed_mps[tail]] * (n - 1))
    slope = np.concatenate([cycle.slope_rad] + [cycle.slope_rad[tail]] * (n - 1))
    lines = cycle.lines + cycle.lines[1:] * (n - 1) if cycle.lines else ()
    return Cycle(f"{cycle.name}x{n}", time, speed, slope, cycle.source, lines)


ROAD_STEP_S = 1.0   # time step of the grid a road is sampled on


def with_road(cycle: Cycle, distance_m: list[float], grade_percent: list[float]) -> Cycle:
    """``cycle`` on a road whose grade [%] is linear in distance between the points
    ``distance_m`` (increasing from 0) and constant after the last. The distance is that of
    the reference speed integrated over time, so the hill is at the same time in every run.
    The cycle is resampled on its own times plus one every ROAD_STEP_S, speed linear in
    time; the road's slope atan(grade / 100) adds to the slope the cycle already has."""
    t = np.union1d(cycle.time_s, np.arange(0.0, cycle.duration_s, ROAD_STEP_S))
    v = np.interp(t, cycle.time_s, cycle.speed_mps)
    d_ref = np.concatenate([[0.0], np.cumsum(np.diff(t) * (v[1:] + v[:-1]) / 2.0)])
    grade = np.interp(d_ref, np.asarray(distance_m, float), np.asarray(grade_percent, float))
    slope = np.interp(t, cycle.time_s, cycle.slope_rad) + np.arctan(grade / 100.0)
    # a point between two of the file's lines belongs to the later one: the first point
    # above a speed limit is then on the line the unsampled cycle would be refused at
    lines = (tuple(cycle.lines[i] for i in np.searchsorted(cycle.time_s, t))
             if cycle.lines else ())
    return Cycle(cycle.name, t, v, slope, cycle.source, lines)
