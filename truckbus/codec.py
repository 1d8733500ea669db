"""Encode a tick's signals into protected frames, and check and decode received ones.

Both directions go through cantools and the DBC; nothing here knows a bit position.
"""

from __future__ import annotations

from dataclasses import dataclass

import can

from truckbus.e2e import crc_byte_index, frame_crc, next_counter

# Kinds of refused frames, counted by the receiver (ECU health)
REFUSALS = ("unknown_id", "bad_dlc", "bad_crc", "bad_counter", "out_of_range")


class Encoder:
    """Frames of the messages a node sends, with counter and CRC filled in."""

    def __init__(self, messages: list):
        self.messages = messages
        self._crc_at = {m.frame_id: crc_byte_index(m) for m in messages}
        self._limits = {m.frame_id: {s.name: _raw_limits(s) for s in m.signals}
                        for m in messages}

    def encode(self, message, values: dict[str, float], counter: int) -> can.Message:
        vals = {}
        for s in message.signals:
            if s.name == "crc":
                vals["crc"] = 0
            elif s.name == "alive_counter":
                vals["alive_counter"] = counter
            else:
                lo, hi = self._limits[message.frame_id][s.name]
                x = values[s.name]
                vals[s.name] = lo if x < lo else (hi if x > hi else x)   # sensor saturates
        data = bytearray(message.encode(vals, scaling=True, strict=False))
        i = self._crc_at[message.frame_id]
        data[i] = frame_crc(bytes(data), i)
        return can.Message(arbitration_id=message.frame_id, is_extended_id=True,
                           data=bytes(data))


def _raw_limits(sig) -> tuple[float, float]:
    """The range a sender saturates to: the DBC's [minimum, maximum], within what the
    raw bits can carry (a sensor or estimate clips at its range, it does not wrap)."""
    n = sig.length
    lo_raw, hi_raw = (-(1 << (n - 1)), (1 << (n - 1)) - 1) if sig.is_signed else (0, (1 << n) - 1)
    a, b = lo_raw * sig.scale + sig.offset, hi_raw * sig.scale + sig.offset
    lo, hi = min(a, b), max(a, b)
    if sig.minimum is not None:
        lo = max(lo, sig.minimum)
    if sig.maximum is not None:
        hi = min(hi, sig.maximum)
    return lo, hi


@dataclass
class Checked:
    message: object | None      # the cantools message, None if unknown
    values: dict | None         # decoded physical values when accepted
    refusal: str | None         # one of REFUSALS when refused


class Checker:
    """Checks received frames: identifier, DLC, CRC, alive counter, signal ranges."""

    def __init__(self, messages: list):
        self.by_id = {m.frame_id: m for m in messages}
        self._crc_at = {m.frame_id: crc_byte_index(m) for m in messages}
        self.last_counter: dict[int, int] = {}

    def check(self, frame: can.Message) -> Checked:
        m = self.by_id.get(frame.arbitration_id) if frame.is_extended_id else None
        if m is None or frame.is_remote_frame or frame.is_error_frame:
            return Checked(None, None, "unknown_id")
        data = bytes(frame.data)
        if len(data) != m.length:
            return Checked(m, None, "bad_dlc")
        i = self._crc_at[m.frame_id]
        if data[i] != frame_crc(data, i):
            return Checked(m, None, "bad_crc")
        values = m.decode(data, decode_choices=False, scaling=True)
        in_range = all((s.minimum is None or values[s.name] >= s.minimum)
                       and (s.maximum is None or values[s.name] <= s.maximum) for s in m.signals)
        return self.check_decoded(m, values, in_range)

    def check_decoded(self, m, values: dict, in_range: bool) -> Checked:
        """The checks after decoding, of a frame whose identifier, DLC and CRC passed:
        its alive counter follows the last one of its message, and its signals are in range
        (``in_range``, from ``check`` or a batch decode)."""
        counter = int(values["alive_counter"])
        last = self.last_counter.get(m.frame_id)
        self.last_counter[m.frame_id] = counter
        if last is not None and counter != next_counter(last):
            return Checked(m, None, "bad_counter")
        if not in_range:
            return Checked(m, None, "out_of_range")
        return Checked(m, values, None)
