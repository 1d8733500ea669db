"""A local, reliable CAN hub for two or more processes on one machine.

python-can-remote's websocket server bound to 127.0.0.1; each client gets a port on one
channel inside this process (plant_sim.hub_port), so every frame one client sends
reaches all others, in order, over TCP. A client's queue in the hub is bounded: a slow
reader slows the bus down, and a client that stops reading for hub_port.STALL_S is told
in one line on stderr, counted, and from then on loses the frames its full queue has no
room for (as a CAN controller whose receive buffer overflows), so that it costs the hub
at most its queue and the bus at most STALL_S once. Clients use
``-i remote -c ws://127.0.0.1:PORT/``. With a log file the hub records every frame in
candump -L format itself (a python-can logger on a remote client loses its file at
shutdown), flushes it to the disk at least once a second (LOG_FLUSH_S, so that a replay
of it while the hub runs sees all but the last second), and closes it on SIGINT or
SIGTERM.

The hub serves the CAN websocket and nothing else: python-can-remote's handler also
serves files for any other GET, from a path the request names (``GET /../../etc/passwd``
read the file), so the hub answers every request that is not a websocket upgrade of
``/`` with 404, by a handler of its own on python-can-remote's server (the rest of the
library is kept as it is).
"""

from __future__ import annotations

import signal
import socket
import sys
import threading
import time
from pathlib import Path

import can
from can_remote import RemoteServer
from can_remote.server import ClientRequestHandler

from plant_sim.hub_port import QUEUE_FRAMES, STALL_S, HubPort, close_channel, open_channel

HOST = "127.0.0.1"
LOG_FLUSH_S = 1.0       # the log's longest time in the writer's buffer [s]
SEND_BUFFER = 65536     # a client's socket send buffer in the kernel [bytes]: 2600 frames


class _WebsocketOnly(ClientRequestHandler):
    """python-can-remote's client handler without its web page: a GET that is not a
    websocket upgrade of / is 404."""

    def do_GET(self):
        if self.headers.get("Upgrade", "").lower() == "websocket" and self.path == "/":
            self.request.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER)
            self.start_websocket()
        else:
            self.send_error(404, "this hub serves the CAN websocket at / only")

    def do_HEAD(self):
        self.send_error(404, "this hub serves the CAN websocket at / only")


class Hub:
    def __init__(self, port: int, log: Path | None = None, queue_frames: int = QUEUE_FRAMES,
                 stall_s: float = STALL_S):
        self.channel = open_channel(f"truck-hub-{id(self)}", self._on_stall)
        self.server = RemoteServer(host=HOST, port=port, interface="truck_hub",
                                   channel=self.channel.name, queue_frames=queue_frames,
                                   stall_s=stall_s)
        self.server.RequestHandlerClass = _WebsocketOnly
        self.port = self.server.server_port
        self._log = None
        self._stop = threading.Event()
        if log is not None:
            self._tap = HubPort(self.channel.name, queue_frames, stall_s=None)  # waited for
            self._log = can.CanutilsLogWriter(log, channel="can0")
            self._logger = threading.Thread(target=self._record, daemon=True)
            self._logger.start()

    @property
    def url(self) -> str:
        return f"ws://{HOST}:{self.port}/"

    def _record(self) -> None:
        flushed = time.monotonic()
        while not self._stop.is_set():
            msg = self._tap.recv(0.1)
            if msg is not None:
                self._write(msg)
            if time.monotonic() - flushed >= LOG_FLUSH_S:
                self._log.file.flush()
                flushed = time.monotonic()

    @property
    def stalled(self) -> int:
        """Clients that stopped reading."""
        return self.channel.stalled

    @property
    def dropped(self) -> int:
        """Frames dropped for them."""
        return self.channel.dropped

    @property
    def waits(self) -> int:
        """Frames a sender waited to queue for a slow reader."""
        return self.channel.waits

    @property
    def waited_s(self) -> float:
        """How long the senders waited, in all [s]."""
        return self.channel.waited_s

    def _on_stall(self, port: HubPort) -> None:
        peers = [client._ws.socket for client in list(self.server.clients) if client.bus is port]
        try:
            peer = "%s:%d" % peers[0].getpeername()
        except (IndexError, OSError):
            peer = "a client"
        print(f"hub: {peer} stalled, {port.queue_frames} frames queued and none taken for "
              f"{port.stall_s:g} s: the frames its queue has no room for are dropped from now on",
              file=sys.stderr, flush=True)

    def _write(self, msg: can.Message) -> None:
        msg.channel = None          # logged as can0, not the hub's internal channel name
        self._log.on_message_received(msg)

    def serve_forever(self) -> None:
        self.server.serve_forever(poll_interval=0.1)

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()
        if self._log is not None:
            self._stop.set()
            self._logger.join(1.0)
            while (msg := self._tap.recv(0)) is not None:     # what is still queued
                self._write(msg)
            self._log.stop()
            self._tap.shutdown()
        close_channel(self.channel.name)


def quiet_on_lost_connections(args) -> None:
    """A client's thread that ends on its closed connection (a client gone, or one the hub
    disconnected, which it has said) is no error of the hub's."""
    if not issubclass(args.exc_type, OSError):
        threading.__excepthook__(args)


def run_hub(port: int, log: Path | None) -> int:
    threading.excepthook = quiet_on_lost_connections
    hub = Hub(port, log)
    print(f"hub listening on {hub.url}" + (f", logging to {log}" if log else ""), flush=True)

    def stop(signum, frame):
        threading.Thread(target=hub.server.shutdown, daemon=True).start()

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    try:
        hub.serve_forever()
    finally:
        hub.close()
        print(f"hub stopped ({hub.stalled} stalled clients, {hub.dropped} frames dropped for "
              f"them; slow readers held the senders back {hub.waits} times, "
              f"{hub.waited_s:.1f} s)", file=sys.stderr, flush=True)
    return 0
