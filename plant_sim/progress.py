"""A progress bar on a terminal (stderr); when stderr is not a terminal, silent, or with
``piped_lines`` a plain line at every tenth of the work (for logs of long jobs)."""

from __future__ import annotations

import sys
import time


class ProgressBar:
    def __init__(self, label: str, stream=sys.stderr, width: int = 30, piped_lines: bool = False):
        self.label, self.stream, self.width = label, stream, width
        self.enabled = stream.isatty()
        self.piped_lines = piped_lines and not self.enabled
        self._tenth = 0
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int, note: str | None = None) -> None:
        """``note`` replaces the time left estimated from ``done / total``."""
        if self.piped_lines and total and done * 10 // total > self._tenth:
            self._tenth = done * 10 // total
            elapsed = time.perf_counter() - self.t0
            self.stream.write(f"{self.label}: {done}/{total}, {elapsed:.0f} s, {note or ''}\n")
            self.stream.flush()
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
