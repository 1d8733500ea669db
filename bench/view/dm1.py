"""The ECU's DM1 and DM2 as a receiver reads them: python-can-j1939's J1939-21 data link
layer reassembles a TP.BAM, and its DM1 parser decodes lamps and DTCs (J1939-73), driven
frame by frame without its ECU thread or a bus of its own. can-j1939 has no DM2 parser;
DM2 has DM1's format, so a second DM1 parser is bound to DM2's PGN."""

from __future__ import annotations

import j1939
from j1939.j1939_21 import J1939_21

PGNS = (j1939.ParameterGroupNumber.PGN.DM01, j1939.ParameterGroupNumber.PGN.DM02)


class Dm1Receiver:
    def __init__(self):
        self.delivered, self.decoded, self._subscribers = [], [], []
        self.dll = J1939_21(lambda *frame: None, lambda: None, self._deliver, 1, None, None,
                            lambda address: False)
        for pgn in PGNS:
            parser = j1939.Dm1(self)           # a Dm1 asks its CA only to subscribe
            parser._pgn = pgn
            parser.subscribe(lambda sa, lamps, dtcs, t, pgn=pgn: self.decoded.append(
                (pgn, sa, lamps, [(d["spn"], d["fmi"], d["oc"]) for d in dtcs])))

    def subscribe(self, callback):
        self._subscribers.append(callback)

    def _deliver(self, priority, pgn, sa, dest, timestamp, data):
        self.delivered.append((pgn, bytes(data)))
        for callback in self._subscribers:
            callback(priority, pgn, sa, timestamp, data)

    def feed(self, frames):
        """Each frame (a can.Message) through the data link layer: what was decoded so far,
        (pgn, source address, lamps, [(spn, fmi, occurrences)])."""
        for f in frames:
            self.dll.notify(f.arbitration_id, f.data, f.timestamp)
        return self.decoded
