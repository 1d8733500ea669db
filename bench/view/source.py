"""Where the view's frames come from: a live bus (BusSource), opened again while it is
lost (the hub restarted), or a log (LogPlayer) with play, pause, seek and speed. Each
runs in a thread of its own and hands every frame to a ViewState."""

from __future__ import annotations

import threading
import time
from pathlib import Path

from bench.view.state import ViewState
from ecu_diag.replay import read_log
from truckbus.bus import BusError, close_lost, lost_bus_errors, open_bus

RETRY_S = 0.5          # between two attempts to open a lost bus [s]


class BusSource:
    """The live bus, read as fast as it sends (so the view never holds the hub back)."""

    def __init__(self, state: ViewState, interface: str | None, channel: str | None,
                 bitrate: int | None = None):
        self.state, self.args = state, (interface, channel, bitrate)
        self.name = f"{interface or '(config)'} {channel or ''}".strip()
        self.lost = 0                       # times the bus went away
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="view-bus", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                bus = open_bus(*self.args)
            except BusError as exc:
                self.state.status = f"cannot open the bus {self.name}: {exc}; trying again"
                self._stop.wait(RETRY_S)
                continue
            self.state.status = f"listening on {self.name}"
            try:
                while not self._stop.is_set():
                    msg = bus.recv(0.05)
                    if msg is not None:
                        self.state.on_frame(msg)
            except lost_bus_errors() as exc:
                self.lost += 1
                self.state.status = f"lost the bus {self.name} ({exc}); reconnecting"
            finally:
                close_lost(bus)
            self._stop.wait(RETRY_S)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)


class LogPlayer:
    """A log (any format ecu-diag replay reads) played at ``speed`` times its own pace.
    Frames are read once; a seek plays the frames before the new point at once, from a
    cleared state, so that the page shows what it showed when playback passed there."""

    def __init__(self, state: ViewState, path: Path, speed: float = 1.0):
        self.state, self.path = state, path
        self.frames = list(read_log(path))
        if not self.frames:
            raise ValueError(f"{path}: no frames")
        self.start_ts, self.end_ts = self.frames[0].timestamp, self.frames[-1].timestamp
        self.speed = speed
        self.playing = False
        self._next = 0                      # index of the next frame to play
        self._moves = 0                     # seeks and speed changes: playback re-anchors
        self._lock = threading.Condition()
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="view-log", daemon=True)

    @property
    def position_s(self) -> float:
        """Where playback is, in seconds from the log's start."""
        with self._lock:
            i = min(self._next, len(self.frames) - 1)
            return self.frames[i].timestamp - self.start_ts if self._next else 0.0

    @property
    def duration_s(self) -> float:
        return self.end_ts - self.start_ts

    @property
    def done(self) -> bool:
        return self._next >= len(self.frames)

    def start(self) -> None:
        self.state.status = f"log {self.path.name}: paused"
        self._thread.start()

    def play(self) -> None:
        with self._lock:
            self.playing = True
            self._lock.notify_all()

    def pause(self) -> None:
        with self._lock:
            self.playing = False
            self.state.status = f"log {self.path.name}: paused"

    def set_speed(self, speed: float) -> None:
        with self._lock:
            self.speed = speed
            self._moves += 1
            self._lock.notify_all()

    def seek(self, seconds: float) -> None:
        """Play everything before ``seconds`` from the log's start at once."""
        with self._lock:
            self.state.reset()
            target = self.start_ts + seconds
            self._next = 0
            while self._next < len(self.frames) and self.frames[self._next].timestamp <= target:
                self.state.on_frame(self.frames[self._next])
                self._next += 1
            self.state.flush()
            self._moves += 1
            self._lock.notify_all()

    def _run(self) -> None:
        while True:
            with self._lock:
                while not self._stop and (not self.playing or self.done):
                    if self.done and self.playing:
                        self.playing = False
                        self.state.flush()
                        self.state.status = f"log {self.path.name}: at its end"
                    self._lock.wait(0.2)
                if self._stop:
                    return
                self.state.status = f"log {self.path.name}: playing at {self.speed:g}x"
                anchor_wall, anchor_ts = time.monotonic(), self.frames[self._next].timestamp
                speed, moves = self.speed, self._moves
            while True:                     # play until paused, seeked, re-speeded or done
                with self._lock:
                    if self._stop or not self.playing or self.done or moves != self._moves:
                        break
                    msg = self.frames[self._next]
                    due = anchor_wall + (msg.timestamp - anchor_ts) / speed
                    if due <= time.monotonic():
                        self.state.on_frame(msg)
                        self._next += 1
                        continue
                time.sleep(min(0.005, max(0.0, due - time.monotonic())))

    def stop(self) -> None:
        with self._lock:
            self._stop = True
            self._lock.notify_all()
        self._thread.join(2.0)
