"""End-to-end protection of periodic frames: a 4-bit alive counter and a CRC-8.

CRC-8 SAE J1850 as AUTOSAR's Crc_CalculateCRC8 (used by E2E Profile 1): polynomial
0x1D, initial value 0xFF, final XOR 0xFF; check value 0x4B for b"123456789". It is
computed over the frame's bytes other than the CRC's own byte, in order.
"""

from __future__ import annotations


def _table() -> list[int]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return table


CRC8_TABLE = _table()


def crc8_sae_j1850(data: bytes) -> int:
    crc = 0xFF
    for b in data:
        crc = CRC8_TABLE[crc ^ b]
    return crc ^ 0xFF


def crc_byte_index(message) -> int:
    """The byte that holds the message's ``crc`` signal (8 bits, byte-aligned)."""
    sig = message.get_signal_by_name("crc")
    return sig.start // 8


def frame_crc(data: bytes, crc_index: int) -> int:
    return crc8_sae_j1850(data[:crc_index] + data[crc_index + 1:])


def next_counter(counter: int) -> int:
    return (counter + 1) & 0x0F
