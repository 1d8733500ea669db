"""A client's port on the hub: the python-can interface ``truck_hub`` (registered in
pyproject.toml under python-can's ``can.interface`` entry points), which the hub's
websocket server opens for each client it serves.

All ports of one hub share a channel. A frame one port sends is put into every other
port's queue whose filters accept it (the client's ``can_filters``, applied as a CAN
controller's acceptance filter, so a client that only sends costs nothing). Ports join
and leave under the channel's lock, so that one leaving never makes another miss a
frame. A queue holds at most ``queue_frames`` frames; a sender waits for room, so a
client that reads slowly slows the bus down and loses nothing. A queue that stays full
for ``stall_s`` is a stalled client: from then on it never holds the bus again, its
frames are dropped while its queue is full and counted, and the channel's ``on_stall``
is told. A port opened with ``stall_s=None`` (the hub's own log) is waited for, always.
The hub sets both in its server's configuration, which overrides what a client asks for.

Only a hub's process has a channel: anywhere else the interface refuses to open.
"""

from __future__ import annotations

import copy
import queue
import threading
import time
from typing import Callable

import can

QUEUE_FRAMES = 4096     # a client's queue in the hub [frames]: 0.7 s of the plant's 560 frames/s at 10x
STALL_S = 2.0           # a full queue that long with no frame taken is a stalled client [s]


class Channel:
    """The ports of one hub, and what to do with a stalled one."""

    def __init__(self, name: str, on_stall: Callable[["HubPort"], None]):
        self.name = name
        self.on_stall = on_stall
        self.ports: list[HubPort] = []
        self.lock = threading.Lock()
        self.stalled = 0                # ports that stopped reading
        self.dropped = 0                # frames dropped for them
        self.waits = 0                  # frames a sender waited to queue (a slow reader)
        self.waited_s = 0.0             # how long, in all [s]


_channels: dict[str, Channel] = {}


def open_channel(name: str, on_stall: Callable[["HubPort"], None]) -> Channel:
    _channels[name] = Channel(name, on_stall)
    return _channels[name]


def close_channel(name: str) -> None:
    _channels.pop(name, None)


def _accepts(filters, msg: can.Message) -> bool:
    """python-can's filter rule: (id & can_mask) == (can_id & can_mask), and the id's
    kind where a filter names it; no filters accept every frame."""
    return not filters or any(
        (msg.arbitration_id ^ f["can_id"]) & f["can_mask"] == 0
        and f.get("extended", msg.is_extended_id) == msg.is_extended_id for f in filters)


class HubPort(can.BusABC):
    def __init__(self, channel: str, queue_frames: int = QUEUE_FRAMES,
                 stall_s: float | None = STALL_S, receive_own_messages: bool = False, **kwargs):
        if channel not in _channels:
            raise can.CanInitializationError(
                f"truck_hub: no hub channel {channel!r} in this process (run plant-sim hub)")
        super().__init__(channel=channel, **kwargs)
        self.channel_info = f"truck hub channel {channel}"
        self.queue_frames = queue_frames
        self.stall_s = stall_s
        self.lossy = False              # it stalled once: its frames are dropped when full
        self._channel = _channels[channel]
        self._own = receive_own_messages
        self.queue: queue.Queue[can.Message] = queue.Queue(queue_frames)
        with self._channel.lock:
            self._channel.ports.append(self)

    def _recv_internal(self, timeout: float | None):
        try:
            return self.queue.get(timeout=timeout), True      # filtered when queued
        except queue.Empty:
            return None, True

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        stamp = time.time()
        with self._channel.lock:
            ports = [p for p in self._channel.ports if p is not self or self._own]
        for port in ports:
            if _accepts(port.filters, msg):
                frame = copy.deepcopy(msg)
                frame.timestamp = stamp
                frame.channel = self._channel.name
                frame.is_rx = port is not self
                port._put(frame)

    def _put(self, frame: can.Message) -> None:
        try:
            self.queue.put_nowait(frame)
            return
        except queue.Full:
            pass
        if not self.lossy:
            start = time.monotonic()
            try:
                self.queue.put(frame, timeout=self.stall_s)
                return
            except queue.Full:
                pass
            finally:
                with self._channel.lock:
                    self._channel.waits += 1
                    self._channel.waited_s += time.monotonic() - start
        with self._channel.lock:
            self._channel.dropped += 1
            stalls, self.lossy = not self.lossy, True
            self._channel.stalled += stalls
        if stalls:
            self._channel.on_stall(self)

    def shutdown(self) -> None:
        super().shutdown()
        with self._channel.lock:
            if self in self._channel.ports:
                self._channel.ports.remove(self)
