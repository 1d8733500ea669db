"""One frame at a time, packed as ``truckbus.batch.BatchCodec`` packs runs: for a node's
per-tick frames, where cantools' general encoder costs tens of microseconds a frame.

The layout is read from the cantools messages, never written here. Each frame is bit for
bit what ``truckbus.codec.Encoder`` gives through cantools (saturation at the sender's
range, round half to even, two's complement, CRC-8 over the other bytes);
tests/test_batch_codec.py checks it. It codes what BatchCodec codes, and refuses the rest
by name.
"""

from __future__ import annotations

import can

from truckbus.codec import _raw_limits
from truckbus.e2e import CRC8_TABLE, crc_byte_index


class LayoutError(ValueError):
    """A message has a layout the Packer and the batch codec do not handle; names it."""


def check_codable(message) -> None:
    """Refuse, by name, a message with a layout the Packer (and truckbus.batch's
    BatchCodec) does not cover."""
    if message.is_multiplexed() or message.length > 8:
        raise LayoutError(f"{message.name}: multiplexed or longer than 8 bytes")
    for s in message.signals:
        if s.byte_order != "little_endian" or s.conversion.is_float or s.conversion.choices:
            raise LayoutError(f"{message.name}.{s.name}: only little-endian integer "
                                  "signals without value tables are batch-coded")


class _Layout:
    def __init__(self, message):
        check_codable(message)
        self.length = message.length
        self.crc_at = crc_byte_index(message)
        self.counter_at = message.get_signal_by_name("alive_counter").start
        # (name, start bit, mask, offset, scale, lowest, highest) of each value signal
        self.fields = [(s.name, s.start, (1 << s.length) - 1, s.conversion.offset,
                        s.conversion.scale, *_raw_limits(s))
                       for s in message.signals if s.name not in ("crc", "alive_counter")]


class Packer:
    """Frames of the messages a node sends, with counter and CRC filled in: the same
    call and the same bytes as truckbus.codec.Encoder."""

    def __init__(self, messages: list):
        self._layouts = {m.frame_id: _Layout(m) for m in messages}

    def encode(self, message, values: dict[str, float], counter: int) -> can.Message:
        return can.Message(arbitration_id=message.frame_id, is_extended_id=True,
                           data=self.pack(message, values, counter))

    def pack(self, message, values: dict[str, float], counter: int) -> bytes:
        """The frame's data bytes."""
        lay = self._layouts[message.frame_id]
        word = (counter & 0x0F) << lay.counter_at
        for name, start, mask, offset, scale, lo, hi in lay.fields:
            x = values[name]
            x = lo if x < lo else (hi if x > hi else x)               # the sender saturates
            word |= (round((x - offset) / scale) & mask) << start     # half to even
        data = bytearray(word.to_bytes(8, "little")[:lay.length])
        crc = 0xFF                        # CRC-8 SAE J1850 (truckbus.e2e) of the other bytes
        for i, b in enumerate(data):
            if i != lay.crc_at:
                crc = CRC8_TABLE[crc ^ b]
        data[lay.crc_at] = crc ^ 0xFF
        return bytes(data)
