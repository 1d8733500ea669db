"""CUSUM test quantity (spec 4.5.1): s = |r| - nu, g += s, T = g - min g, alarm T > J.

T = g - min_{i<=t} g_i is kept as the equivalent recursion T = max(0, T + s): one
state, bounded below by 0 (fixed-point range [0, T_max]). The quantity is not updated
while its test is not valid.
"""

from __future__ import annotations


def cusum_step(T: float, r: float, nu: float) -> float:
    T = T + (r if r >= 0.0 else -r) - nu
    return T if T > 0.0 else 0.0
