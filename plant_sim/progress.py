"""A progress bar on a terminal (stderr); silent when stderr is not a terminal."""

from __future__ import annotations

import sys
import time


class ProgressBar:
    def __init__(self, label: str, stream=sys.stderr, width: int = 30):
        self.label, self.stream, self.width = label, stream, width
        self.enabled = stream.isatty()
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int, note: str | None = None) -> None:
        """``note`` replaces the time left estimated from ``done / total``."""
        if not self.enabled:
            return
        frac = done / total if total else 1.0
        bar = "#" * int(frac * self.width)
        elapsed = time.perf_counter() - self.t0
        eta = elapsed / frac - elapsed if frac > 0 else 0.0
        tail = note or f"{eta:5.1f} s left"
        self.stream.write(f"\r{self.label} [{bar:<{self.width}}] {done}/{total} "
                          f"{elapsed:5.1f} s, {tail} ")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()
