"""Whole runs of frames at once: the DBC's messages packed and unpacked as numpy arrays.

The layout is read from the cantools messages, never written here. Each frame comes
out bit for bit as ``truckbus.codec.Encoder`` gives it through cantools (saturation at
the sender's range, round half to even, two's complement, CRC-8 over the other bytes),
and decoding gives the values cantools' ``decode`` gives, with the same Python types
(tests/test_batch_codec.py checks both on every frame of runs). It covers little-endian
integer signals of non-multiplexed messages, which is all the truck's DBC uses; a
message it cannot code is refused by name.
"""

from __future__ import annotations

import numpy as np

from truckbus.codec import _raw_limits
from truckbus.e2e import CRC8_TABLE, crc_byte_index
from truckbus.packer import LayoutError, check_codable

_CRC_TABLE = np.array(CRC8_TABLE, dtype=np.uint8)


def _integer(conversion) -> bool:
    """cantools decodes to int when scale and offset are both ints (Identity or
    LinearIntegerConversion), to float otherwise."""
    return isinstance(conversion.scale, int) and isinstance(conversion.offset, int)


class BatchCodec:
    """Pack and unpack one message over n frames: values are arrays of length n."""

    def __init__(self, message):
        check_codable(message)
        self.message = message
        self.signals = list(message.signals)
        self.crc_at = crc_byte_index(message)
        self.limits = {s.name: _raw_limits(s) for s in self.signals}

    def crc(self, data: np.ndarray) -> np.ndarray:
        """CRC-8 SAE J1850 (truckbus.e2e) of each row's bytes other than the CRC byte."""
        crc = np.full(len(data), 0xFF, dtype=np.uint8)
        for i in range(data.shape[1]):
            if i != self.crc_at:
                crc = _CRC_TABLE[crc ^ data[:, i]]
        return crc ^ 0xFF

    def encode(self, values: dict[str, np.ndarray], counter: np.ndarray) -> np.ndarray:
        """(n, length) uint8 frames; ``values`` holds every signal but crc and alive_counter."""
        n = len(counter)
        word = np.zeros(n, dtype=np.uint64)
        for s in self.signals:
            if s.name == "crc":
                continue
            if s.name == "alive_counter":
                raw = np.asarray(counter, dtype=np.int64)
            else:
                lo, hi = self.limits[s.name]
                x = np.asarray(values[s.name], dtype=float)
                if not np.isfinite(x).all():          # cantools refuses them too
                    i = int(np.flatnonzero(~np.isfinite(x))[0])
                    raise LayoutError(f"{self.message.name}.{s.name}: {x[i]} at frame {i} "
                                          "is not a number a frame can carry")
                x = np.clip(x, lo, hi)                # the sensor saturates
                c = s.conversion
                raw = np.rint((x - c.offset) / c.scale).astype(np.int64)      # round half to even
            mask = np.uint64((1 << s.length) - 1)
            word |= (raw.astype(np.uint64) & mask) << np.uint64(s.start)
        data = word.astype("<u8").view(np.uint8).reshape(n, 8)[:, :self.message.length].copy()
        data[:, self.crc_at] = self.crc(data)
        return data

    def decode(self, data: np.ndarray) -> tuple[dict[str, list], np.ndarray, np.ndarray]:
        """Of (n, length) uint8 frames: the values of each signal as lists (int or float, as
        cantools gives them), whether each frame's CRC holds, and whether every signal of
        each frame is within the DBC's [minimum, maximum]."""
        n, length = data.shape
        padded = np.zeros((n, 8), dtype=np.uint8)
        padded[:, :length] = data
        word = padded.view("<u8").reshape(n)
        values, in_range = {}, np.ones(n, dtype=bool)
        for s in self.signals:
            raw = ((word >> np.uint64(s.start)) & np.uint64((1 << s.length) - 1)).astype(np.int64)
            if s.is_signed:
                raw = np.where(raw >= 1 << (s.length - 1), raw - (1 << s.length), raw)
            c = s.conversion
            x = raw * c.scale + c.offset if _integer(c) else raw.astype(float) * c.scale + c.offset
            if s.minimum is not None:
                in_range &= x >= s.minimum
            if s.maximum is not None:
                in_range &= x <= s.maximum
            values[s.name] = x.tolist()
        return values, self.crc(data) == data[:, self.crc_at], in_range
