"""Sensors (spec 4.3, Table 4.1): 80 Hz samples with band-limited white noise.

Each sensor draws its own normal streams, seeded from the run's seed and the
sensor's name, so a sensor's noise does not depend on which other sensors exist and
the same seed gives the same samples bit for bit. Noise is drawn in blocks.
"""

from __future__ import annotations

import functools
import math
import tomllib
import zlib
from dataclasses import dataclass

import numpy as np

from plant_sim.models.base import kernel
from plant_sim.params import DATA

BLOCK = 4096


@dataclass(frozen=True)
class SensorSpec:
    name: str
    signal: str
    unit: str
    additive_power: float
    proportional_power: float
    fault: str


def load_sensor_specs() -> tuple[float, dict[str, SensorSpec]]:
    raw = _sensor_file()
    specs = {name: SensorSpec(name, s["signal"], s["unit"], float(s["additive_power"]),
                              float(s["proportional_power"]), s["fault"])
             for name, s in raw["sensor"].items()}
    return float(raw["sample_rate"]["value"]), specs


@functools.cache
def _sensor_file() -> dict:
    """data/sensors.toml, read once a process (its specs are made anew each call)."""
    return tomllib.loads((DATA / "sensors.toml").read_text())


class _Stream:
    """A sensor's normal noise, N(0, 1) samples drawn BLOCK at a time."""

    def __init__(self, seed: int, name: str, part: int):
        key = (zlib.crc32(name.encode()), part)
        self._rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=key)))

    def block(self) -> np.ndarray:
        """The next BLOCK samples."""
        return self._rng.standard_normal(BLOCK)

    def first(self, n: int) -> np.ndarray:
        """The first n samples of a fresh stream: its first blocks, cut at n."""
        return np.concatenate([self.block() for _ in range(-(-n // BLOCK))])[:n]


@kernel
def measured(y, n_p, n_a, offset):
    """(4.3): a sensor's measurement of y with proportional and additive noise and its
    offset; floats or arrays alike."""
    return y + y * n_p + n_a + offset


class SensorSet:
    def __init__(self, specs: dict[str, SensorSpec], sample_rate: float, seed: int):
        self.specs = specs
        self.names = list(specs)
        # Band-Limited White Noise: sigma = sqrt(power / sample period)  (docs/readings.md)
        self._sig_a = np.array([math.sqrt(s.additive_power * sample_rate) for s in specs.values()])
        self._sig_p = np.array([math.sqrt(s.proportional_power * sample_rate)
                                for s in specs.values()])
        self._seed = seed
        self._add = [_Stream(seed, n, 0) for n in self.names]
        self._prop = [_Stream(seed, n, 1) for n in self.names]
        self.signals = [s.signal for s in specs.values()]
        self.offsets = np.zeros(len(self.names))     # a fault's offset, by sensor

    def noise_block(self) -> tuple[np.ndarray, np.ndarray]:
        """The next BLOCK ticks of every sensor's additive and proportional noise,
        (BLOCK, sensors) each: n_a and n_p of (4.3)."""
        n_a = np.stack([s * z.block() for s, z in zip(self._sig_a, self._add)], axis=1)
        n_p = np.stack([s * z.block() for s, z in zip(self._sig_p, self._prop)], axis=1)
        return n_a, n_p

    def run_of(self, i: int, y: np.ndarray, offset: np.ndarray) -> np.ndarray:
        """Sensor i's measurements over a whole run of true values ``y`` (one a tick, from
        tick 0) with ``offset`` at each tick: what the simulator measures tick by tick."""
        n = len(y)
        seed, name = self._seed, self.names[i]
        n_a = self._sig_a[i] * _Stream(seed, name, 0).first(n)
        n_p = self._sig_p[i] * _Stream(seed, name, 1).first(n)
        return measured(y, n_p, n_a, offset)
