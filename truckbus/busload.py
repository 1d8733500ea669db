"""Bus load of the DBC's periodic schedule with worst-case bit stuffing.

A classical frame with a 29-bit identifier and n data bytes has 67 + 8n bits, of
which 54 + 8n are subject to stuffing; at worst one stuff bit follows every four,
so floor((54 + 8n - 1) / 4) are added (Davis, Burns, Bril, Lukkien 2007, for the
11-bit case with g = 34; g = 54 for extended frames).
"""

from __future__ import annotations


def frame_bits(n_bytes: int, extended: bool = True) -> int:
    g = 54 if extended else 34
    overhead = 67 if extended else 47
    return overhead + 8 * n_bytes + (g + 8 * n_bytes - 1) // 4


def schedule(db) -> list[tuple[str, float, int]]:
    """(message, frames per second, bits per frame) of every periodic message."""
    rows = []
    for m in db.messages:
        if m.cycle_time:
            rows.append((m.name, 1000.0 / m.cycle_time, frame_bits(m.length, m.is_extended_frame)))
    return rows


def bus_load(db, bitrate: float) -> float:
    return sum(rate * bits for _, rate, bits in schedule(db)) / bitrate


def report(db) -> str:
    lines = [f"{'message':20} {'cycle ms':>9} {'frames/s':>9} {'bits':>5} {'bit/s':>9}"]
    total = 0.0
    for name, rate, bits in schedule(db):
        lines.append(f"{name:20} {1000 / rate:9.1f} {rate:9.1f} {bits:5d} {rate * bits:9.0f}")
        total += rate * bits
    lines.append(f"{'total':20} {'':9} {'':9} {'':5} {total:9.0f}")
    for bitrate in (250_000, 500_000):
        lines.append(f"bus load at {bitrate // 1000} kbit/s: {total / bitrate:.1%} "
                     "(worst-case bit stuffing)")
    return "\n".join(lines)
