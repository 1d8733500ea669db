"""ecu-diag tester: a UDS tester on udsoncan over can-isotp, for the ECU's diagnostic
contract (truckbus.diag): what a diagnostician reads, in words and units.

    ecu-diag tester -i remote -c ws://127.0.0.1:54701/ dtcs
    ecu-diag tester ... snapshot P1A03 | clear | read 0xFD00 [0xF195 ...] | session 3
"""

from __future__ import annotations

import argparse
import logging
import sys

import isotp
import udsoncan
from udsoncan.client import Client
from udsoncan.connections import PythonIsoTpConnection
from udsoncan.exceptions import (ConfigError, InvalidResponseException, NegativeResponseException,
                                 TimeoutException, UnexpectedResponseException)

from ecu_diag.calibration import load_calibration
from truckbus import diag
from truckbus.bus import open_bus



def parse_dtc(text: str, descriptions: dict[int, str]) -> int:
    """P1A03, P1A03-00 or the hex number 1A0300 / 0x1A0300 -> the 3-byte DTC of the
    calibration."""
    t = text.strip().upper()
    try:
        if t[:1] in diag.DTC_LETTERS and len(t) in (5, 8) and (len(t) == 5 or t[5] == "-"):
            high = diag.DTC_LETTERS.index(t[0]) << 14 | int(t[1], 16) << 12 | int(t[2:5], 16)
            number = high << 8 | (int(t[6:8], 16) if len(t) == 8 else 0)
        else:
            number = int(t, 16)
    except ValueError:
        raise ValueError(f"DTC {text!r}: expected P1A03, P1A03-00 or a hex number like 1A0300") from None
    if number not in descriptions:
        raise ValueError(f"DTC {text!r}: the calibration has no such DTC "
                         f"({', '.join(diag.dtc_code(n) for n in sorted(descriptions))})")
    return number


class _Codec(udsoncan.DidCodec):
    def __init__(self, did: diag.Did):
        self.did = did

    def encode(self, values):
        return self.did.encode(values)

    def decode(self, payload):
        return self.did.decode(bytes(payload))

    def __len__(self):
        return self.did.size


def client_config(timeout: float) -> dict:
    config = dict(udsoncan.configs.default_client_config)
    config.update(data_identifiers={did: _Codec(d) for did, d in diag.DIDS.items()},
                  dtc_snapshot_did_size=2, extended_data_size=1, request_timeout=timeout,
                  p2_timeout=max(1.0, diag.P2_MS / 1000), p2_star_timeout=diag.P2_STAR_MS / 1000,
                  security_algo=lambda level, seed, params: diag.security_key(seed),
                  exception_on_unexpected_response=True)
    return config


def connection(bus) -> PythonIsoTpConnection:
    address = isotp.Address(isotp.AddressingMode.NormalFixed_29bits,
                            source_address=diag.TESTER_ADDRESS, target_address=diag.ECU_ADDRESS)
    return PythonIsoTpConnection(isotp.CanStack(bus, address=address,
                                                 params={"tx_padding": diag.PADDING}))


def _status(status: int) -> str:
    return f"0x{status:02X} " + (", ".join(diag.status_names(status)) or "no bit set")


def _fields(did: int, values: dict) -> str:
    units = {f.name: f.unit for f in diag.DIDS[did].fields}
    return ", ".join(f"{k} {_value(v)}{' ' + units[k] if units.get(k) else ''}"
                     for k, v in values.items())


def _value(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


DEFAULT_MASK = 0x8F     # testFailed, ...ThisOperationCycle, pending, confirmed, warning


def dtcs(client: Client, descriptions: dict[int, str], mask: int, out) -> list[int]:
    """Print the DTCs with a bit of ``mask``; returns their numbers."""
    r = client.get_dtc_by_status_mask(mask).service_data
    print(f"ECU 0x{diag.ECU_ADDRESS:02X}: {len(r.dtcs)} DTCs with a status bit of mask 0x{mask:02X} "
          f"(status availability mask 0x{r.status_availability.get_byte_as_int():02X})", file=out)
    for d in r.dtcs:
        print(f"  {diag.dtc_code(d.id)}  {descriptions.get(d.id, '(not in the calibration)')}", file=out)
        print(f"      status {_status(d.status.get_byte_as_int())}", file=out)
        ext = client.get_dtc_extended_data_by_dtc_number(d.id, 0xFF, data_size=1).service_data.dtcs[0]
        counters = {n: int.from_bytes(e.raw_data, "big", signed=diag.EXTENDED_RECORDS[n][1] == "b")
                    for e in ext.extended_data for n in [e.record_number]}
        print("      " + ", ".join(f"{diag.EXTENDED_RECORDS[n][0]} {v}" for n, v in counters.items()),
              file=out)
    return [d.id for d in r.dtcs]


def snapshot(client: Client, dtc: int, descriptions: dict[int, str], out) -> None:
    d = client.get_dtc_snapshot_by_dtc_number(dtc, 0xFF).service_data.dtcs[0]
    print(f"{diag.dtc_code(dtc)}  {descriptions.get(dtc, '')}: status {_status(d.status.get_byte_as_int())}",
          file=out)
    if not d.snapshots:
        print("  no freeze frame stored", file=out)
    for s in d.snapshots:
        print(f"  freeze frame 0x{s.record_number:02X} ({diag.SNAPSHOT_RECORDS.get(s.record_number, '?')}):",
              file=out)
        for f in diag.SNAPSHOT.fields:
            print(f"      {f.name:14s} {_value(s.data[f.name])} {f.unit}".rstrip(), file=out)


def read(client: Client, dids: list[int], out) -> None:
    values = client.read_data_by_identifier(dids).service_data.values
    for did in dids:
        if did in values:
            print(f"0x{did:04X} {diag.DIDS[did].name}: {_fields(did, values[did])}", file=out)


def _did(text: str) -> int:
    try:
        did = int(text, 16)
    except ValueError:
        raise ValueError(f"DID {text!r}: expected a hex number like F195") from None
    if did not in diag.DIDS:
        raise ValueError(f"DID {text!r}: not one of the ECU's ({', '.join(f'{d:04X}' for d in diag.DIDS)})")
    return did


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-i", "--interface", help="python-can interface, e.g. remote, socketcan, virtual")
    p.add_argument("-c", "--channel", help="python-can channel, e.g. ws://127.0.0.1:54701/, vcan0")
    p.add_argument("-b", "--bitrate", type=int, help="bitrate for interfaces that set one")
    p.add_argument("--timeout", type=float, default=2.0, help="seconds to wait for an answer (default 2)")
    p.add_argument("--calibration", help="ECU calibration, for the DTCs' texts (default: shipped)")
    sub = p.add_subparsers(dest="action", required=True)
    dt = sub.add_parser("dtcs", help="the stored DTCs: text, status bits and counters")
    dt.add_argument("--mask", type=lambda t: int(t, 16), default=DEFAULT_MASK,
                    help=f"status mask, hex (default {DEFAULT_MASK:02X}: failed, pending, confirmed "
                         "or requesting the indicator; FF: every DTC with a bit set)")
    sub.add_parser("memory", help="every DTC with a status bit, and each one's freeze frames")
    sn = sub.add_parser("snapshot", help="a DTC's freeze frames, with units")
    sn.add_argument("dtc", help="P1A03, P1A03-00 or 1A0300")
    sub.add_parser("clear", help="clear every DTC (0x14 FFFFFF)")
    rd = sub.add_parser("read", help="read data identifiers (hex), e.g. FD00 F195")
    rd.add_argument("dids", nargs="+")
    se = sub.add_parser("session", help="change the diagnostic session: 1 default, 3 extended")
    se.add_argument("number", type=int, choices=sorted(diag.SESSIONS))


def run(args, out=sys.stdout) -> int:
    logging.getLogger("UdsClient").setLevel(logging.CRITICAL)   # its errors are ours to tell
    cal = load_calibration(args.calibration)
    descriptions = {d["uds"]: d["description"].split(": ", 1)[-1] for d in cal["dtc"].values()}
    dtc = parse_dtc(args.dtc, descriptions) if args.action == "snapshot" else None
    dids = [_did(t) for t in args.dids] if args.action == "read" else None
    bus = open_bus(args.interface, args.channel, args.bitrate)
    try:
        with Client(connection(bus), config=client_config(args.timeout)) as client:
            if args.action == "dtcs":
                dtcs(client, descriptions, args.mask, out)
            elif args.action == "memory":
                for number in dtcs(client, descriptions, 0xFF, out):
                    snapshot(client, number, descriptions, out)
            elif args.action == "snapshot":
                snapshot(client, dtc, descriptions, out)
            elif args.action == "clear":
                client.clear_dtc(diag.ALL_DTCS)
                print("all DTCs cleared", file=out)
            elif args.action == "read":
                read(client, dids, out)
            else:
                client.change_session(args.number)
                print(f"session {diag.SESSIONS[args.number]} (0x{args.number:02X})", file=out)
    except TimeoutException:
        raise ValueError(f"no answer from the ECU within {args.timeout} s on "
                         f"{args.interface or '(config)'} {args.channel or ''}") from None
    except NegativeResponseException as exc:
        raise ValueError(f"the ECU refused: {exc.response.code_name} "
                         f"(NRC 0x{exc.response.code:02X})") from None
    except (UnexpectedResponseException, InvalidResponseException, ConfigError) as exc:
        raise ValueError(f"the ECU's answer cannot be read: {exc}") from None
    finally:
        bus.shutdown()
    return 0
