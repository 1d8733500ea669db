"""Open a python-can bus with the same flags as python-can's tools, and one clear error."""

from __future__ import annotations


class BusError(RuntimeError):
    """The CAN interface could not be opened; the message says which."""


def lost_bus_errors() -> tuple[type[BaseException], ...]:
    """What a bus raises once it is gone (the hub killed, the interface unplugged):
    python-can's errors, the OS's, and python-can-remote's closed websocket, which is none
    of them."""
    import can
    from can_remote.websocket import WebsocketClosed
    return can.CanError, OSError, WebsocketClosed


def close_lost(bus) -> None:
    """Shut ``bus`` down; one that is already gone cannot be closed, so it is only marked
    shut (python-can's own shutdown), and is not tried again when it is collected."""
    import can
    try:
        bus.shutdown()
    except lost_bus_errors():
        can.BusABC.shutdown(bus)


# an acceptance filter for a node that only sends: it accepts 0x1FFFFFFF alone, an id no
# J1939 node sends (its source address 0xFF is the global address, never a sender's)
SEND_ONLY = [{"can_id": 0x1FFFFFFF, "can_mask": 0x1FFFFFFF, "extended": True}]


def open_bus(interface: str | None, channel: str | None, bitrate: int | None = None,
             send_only: bool = False):
    """A can.BusABC; left-out arguments come from python-can's configuration file and
    environment. ``send_only``: a node that reads nothing asks the interface (the
    controller, the kernel, the hub) to keep the bus's frames from it.
    (python-can is loaded here, not by the commands that need no bus.)"""
    import can
    kwargs = {k: v for k, v in (("interface", interface), ("channel", channel),
                                ("bitrate", bitrate)) if v is not None}
    if send_only:
        kwargs["can_filters"] = SEND_ONLY
    try:
        return can.Bus(**kwargs)
    except Exception as exc:          # python-can and its plug-ins raise many types
        raise BusError(f"cannot open CAN interface {interface or '(config)'} channel "
                       f"{channel or '(config)'}: {exc}") from None
