"""truck-bench view: a Bokeh server on 127.0.0.1 (unless --address says otherwise) that
serves the page of bench.view.page to each browser, fed by one BusSource or LogPlayer.

Each browser is a session of its own (at most MAX_SESSIONS; an unused one is dropped
after UNUSED_S), and a websocket message is at most MAX_MESSAGE bytes: what a viewer
can cost the server is bounded."""

from __future__ import annotations

import argparse
import signal
import socket
import sys
from pathlib import Path

from bokeh.application import Application
from bokeh.application.handlers.function import FunctionHandler
from bokeh.models import Div
from bokeh.server.server import Server

from bench import tester
from bench.view.page import Page
from bench.view.source import BusSource, LogPlayer
from bench.view.state import ViewState

HOST = "127.0.0.1"
MAX_SESSIONS = 16           # browsers watching at once
UNUSED_S = 10               # a session no browser holds is dropped after this [s]
MAX_MESSAGE = 1 << 20       # the largest websocket message a browser may send [bytes]


def make_server(state: ViewState, port: int, address: str = HOST, player=None,
                memory=None) -> Server:
    sessions = []

    def page(doc):
        live = [s for s in sessions if s.session_context and not s.session_context.destroyed]
        if len(live) >= MAX_SESSIONS:
            doc.add_root(Div(text=f"{MAX_SESSIONS} browsers watch already; try again later"))
            return
        sessions.append(doc)
        Page(doc, state, player, memory)

    if port == 0:                       # a free port, known before the origins are set
        with socket.socket() as probe:
            probe.bind((address, 0))
            port = probe.getsockname()[1]
    origins = sorted({f"{host}:{port}" for host in (address, HOST, "localhost")})
    server = Server({"/": Application(FunctionHandler(page))}, port=port, address=address,
                    allow_websocket_origin=origins,
                    unused_session_lifetime_milliseconds=UNUSED_S * 1000,
                    check_unused_sessions_milliseconds=1000,
                    websocket_max_message_size=MAX_MESSAGE)
    return server


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-i", "--interface", help="python-can interface, e.g. remote, socketcan, virtual")
    p.add_argument("-c", "--channel", help="python-can channel, e.g. ws://127.0.0.1:54701/, vcan0")
    p.add_argument("-b", "--bitrate", type=int,
                   help="bitrate for interfaces that set one; also the bus load's base "
                        "(default 500000)")
    p.add_argument("--log", type=Path, metavar="FILE",
                   help="play a log instead of a live bus (any format ecu-diag replay reads)")
    p.add_argument("--speed", type=float, default=1.0, help="with --log: playback speed (default 1)")
    p.add_argument("--port", type=int, default=5006, help="HTTP port (default 5006; 0: any free)")
    p.add_argument("--address", default=HOST,
                   help="address to listen on (default 127.0.0.1; see docs/view.md before "
                        "exposing it)")


def run(args) -> int:
    if args.log is not None and (args.interface or args.channel):
        raise ValueError("--log plays a file: leave out -i/-c")
    if args.speed <= 0:
        raise ValueError(f"--speed: must be > 0, got {args.speed}")
    state = ViewState(bitrate=args.bitrate or 500_000)
    player = source = memory = None
    if args.log is not None:
        player = LogPlayer(state, args.log, args.speed)
        player.start()
    else:
        source = BusSource(state, args.interface, args.channel, args.bitrate)
        source.start()

        def memory(out):
            tester.run(argparse.Namespace(interface=args.interface, channel=args.channel,
                                          bitrate=args.bitrate, timeout=2.0, calibration=None,
                                          action="memory"), out)
    try:
        server = make_server(state, args.port, args.address, player, memory)
    except OSError as exc:
        raise ValueError(f"cannot listen on {args.address}:{args.port}: {exc}") from None
    server.start()
    print(f"truck-bench view: http://{args.address}:{server.port}/ "
          f"({'log ' + str(args.log) if player else 'bus ' + source.name}; Ctrl-C stops)",
          flush=True)

    def stop(signum, frame):
        server.io_loop.add_callback_from_signal(server.io_loop.stop)
    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    try:
        server.io_loop.start()
    finally:
        (player or source).stop()
        server.stop()
        print("truck-bench view stopped", file=sys.stderr, flush=True)
    return 0
