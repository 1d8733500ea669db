"""ecu-diag: the diagnostic ECU's command line (a thin shell over the library)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ecu_diag.calibration import CalibrationError, load_calibration
from ecu_diag.core import CORES
from ecu_diag.off_board import OFF_BOARD
from truckbus.dbc import DbcError, load_database


def _off_board(argv: list[str]) -> int:
    try:
        from bench.cli import main as bench_main
    except ImportError as exc:
        print(f"ecu-diag: error: {argv[0]} is an off-board tool and needs the bench "
              f"(pip install 'hybrid-truck-diag[bench]'): {exc}", file=sys.stderr)
        return 2
    return bench_main(argv, prog="ecu-diag")


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--system", type=int, choices=(1, 2, 3), required=True,
                   help="diagnosis system (spec 4.4): 1, 2 or 3")
    p.add_argument("--report", type=Path, metavar="OUT.json", help="write the run's report")
    p.add_argument("--dbc", type=Path, help="CAN database (default dbc/truck.dbc)")
    p.add_argument("--calibration", type=Path, help="ECU calibration (default: shipped)")
    p.add_argument("--nvm", type=Path, metavar="FILE",
                   help="keep the DTC memory in FILE and FILE.2 (redundant copies with a "
                   "CRC), from run to run; each run begins a new operation cycle")
    p.add_argument("--vehicle", metavar="VEHICLE",
                   help="the plant's vehicle (a shipped name or a file): refuse a system that "
                        "does not apply to its concept")
    p.add_argument("--core", choices=CORES, default="python",
                   help="diagnosis core: the Python reference (default), the C core (c: "
                        "double) or its float32 build (c-float); the frames sent are the same")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ecu-diag", description="Diagnostic ECU of the hybrid truck: reads the plant's "
        "CAN frames, checks them, diagnoses, and sends status and DM1 frames.")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run on a CAN bus (python-can interface and channel)")
    _add_common(run)
    run.add_argument("-i", "--interface", help="python-can interface, e.g. remote, socketcan, "
                     "virtual (default: python-can's configuration)")
    run.add_argument("-c", "--channel", help="python-can channel, e.g. ws://127.0.0.1:54701/, vcan0")
    run.add_argument("-b", "--bitrate", type=int, help="bitrate for interfaces that set one")
    run.add_argument("--stop-after-idle", type=float, metavar="S",
                     help="finish after S seconds without plant frames, counted from the "
                     "first (it waits for the plant to start)")
    rep = sub.add_parser("replay", help="diagnose a CAN log offline and compare the "
                         "ECU frames with the logged ones")
    rep.add_argument("log", type=Path, help="candump -L (.log), or .asc, .blf, .trc, .csv, .db, "
                     ".mf4 through python-can's LogReader")
    _add_common(rep)
    for name, help_ in OFF_BOARD.items():     # parsed by the bench (bench/cli.py)
        sub.add_parser(name, help=help_, add_help=False)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in OFF_BOARD:
        return _off_board(argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    from ecu_diag.ecu import Ecu
    from ecu_diag.live import run_live
    from truckbus.bus import BusError, open_bus
    from ecu_diag.nvm import Nvm
    from ecu_diag.pairing import PairingError, check, vehicle_concept
    from ecu_diag.replay import LogError, replay
    from ecu_diag.systems import SystemNotBuilt
    try:
        db = load_database(args.dbc)
        cal = load_calibration(args.calibration)
        if args.vehicle:
            check(cal, args.system, vehicle_concept(args.vehicle), args.vehicle)
        if args.report and not args.report.parent.exists():
            raise LogError(f"{args.report}: folder {args.report.parent} does not exist")
        nvm = Nvm(args.nvm) if args.nvm else None
        if args.core == "python":
            ecu = Ecu(db, cal, args.system, nvm=nvm)
        else:                           # the C core's Com and system, built for this calibration
            from ecu_diag.core import library
            ecu = library.ecu(db, cal, args.system, args.core, nvm=nvm)
        if nvm is not None:
            _print_nvm(ecu.nvm_report)
        if args.command == "run":
            bus = open_bus(args.interface, args.channel, args.bitrate)
            print(f"ecu-diag: system {args.system} on {args.interface or 'default'} "
                  f"{args.channel or ''}", file=sys.stderr, flush=True)
            report = run_live(ecu, bus, args.stop_after_idle, cal,
                              f"{args.interface}:{args.channel}")
        else:
            report = replay(ecu, db, args.log)
    except (DbcError, CalibrationError, BusError, LogError, OSError, SystemNotBuilt,
            PairingError) as exc:
        print(f"ecu-diag: error: {exc}", file=sys.stderr)
        return 2
    report["core"] = args.core
    text = json.dumps(report, indent=2)
    if args.report:
        args.report.write_text(text + "\n")
    _print(report)
    if report.get("bus_lost"):
        print(f"ecu-diag: error: {report['bus_lost']}", file=sys.stderr)
        return 2
    if args.command == "replay" and report["replay"]["equal"] is False:
        return 1
    return 0


def _print_nvm(n: dict) -> None:
    if n["loaded_from"]:
        print(f"ecu-diag: NVM {n['file']}: {n['entries']} DTCs in the event memory, from "
              f"{n['loaded_from']}", file=sys.stderr)
    elif not n["problem"]:
        print(f"ecu-diag: NVM {n['file']}: none yet, the memory starts empty", file=sys.stderr)
    if n["problem"]:
        print(f"ecu-diag: NVM {n['file']}: {n['problem']}" + (
            "; no copy is valid: the memory starts empty and DTC P062F is set"
            if n["integrity_failed"] else "; the next write repairs it"), file=sys.stderr)
    if n["unknown_dtcs"]:
        print(f"ecu-diag: NVM {n['file']}: left out DTCs this calibration does not have, "
              f"or its memory has no room for: "
              f"{', '.join(n['unknown_dtcs'])}", file=sys.stderr)


def _print(r: dict) -> None:
    h = r["health"]
    print(f"ecu-diag: system {r['system']} ({r['core']} core), {r['ticks']} ticks "
          f"({r['first_tick']}..{r['last_tick']}), {r['frames_sent']} frames sent")
    print("  refused frames: " + ", ".join(f"{k} {h[k]}" for k in
                                          ("unknown_id", "bad_dlc", "bad_crc", "bad_counter",
                                           "out_of_range")) + f"; timeouts {h['timeouts']}")
    for d in r["dtcs"]:
        ev = "".join(f", {e['event']} at {e['time_s']} s" for e in d["events"])
        print(f"  DTC {d['dtc']} (SPN {d['spn']} FMI {d['fmi']}; {d['description']}): "
              f"status {d['status']}{ev}")
    if not r["dtcs"]:
        print("  no DTC")
    if "nvm" in r:
        n = r["nvm"]
        print(f"  NVM {n['file']}: {n['writes']} writes" + (
            f", {n['unchanged']} left out (the memory unchanged)" if n.get("unchanged") else "") + (
            f", {n['write_errors']} failed ({n['last_write_error']})" if n["write_errors"] else ""))
    if "replay" in r:
        c = r["replay"]
        verdict = {True: "equal", False: "DIFFERENT", None: "nothing to compare"}[c["equal"]]
        print(f"  replay: {c['regenerated_ecu_frames']} ECU frames regenerated, "
              f"{c['logged_ecu_frames']} in the log: {verdict}")


if __name__ == "__main__":
    sys.exit(main())
