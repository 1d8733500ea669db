"""ecu-diag: the diagnostic ECU's command line (a thin shell over the library)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ecu_diag.calibration import CalibrationError, load_calibration
from truckbus.dbc import DbcError, load_database


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--system", type=int, choices=(1, 2, 3), required=True,
                   help="diagnosis system (spec 4.4): 1, 2 or 3")
    p.add_argument("--report", type=Path, metavar="OUT.json", help="write the run's report")
    p.add_argument("--dbc", type=Path, help="CAN database (default dbc/truck.dbc)")
    p.add_argument("--calibration", type=Path, help="ECU calibration (default: shipped)")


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
                     help="finish after S seconds without frames")
    rep = sub.add_parser("replay", help="diagnose a candump -L log offline and compare the "
                         "ECU frames with the logged ones")
    rep.add_argument("log", type=Path)
    _add_common(rep)
    cal = sub.add_parser("calibrate", help="derive each test's CUSUM offset and threshold "
                         "from fault-free runs on the calibration seeds (off-board tool)")
    cal.add_argument("--system", type=int, choices=(1, 2, 3), required=True)
    cal.add_argument("--seeds", type=int, nargs="+", help="calibration seeds (default 1001..1005)")
    cal.add_argument("--calibration", type=Path, help="file to update (default: the shipped one)")
    ev = sub.add_parser("evaluate", help="run scenarios through plant, bus and ECU for each "
                        "system and seed, in parallel, and write report.json, report.md, figures")
    ev.add_argument("--systems", type=int, nargs="+", choices=(1, 2, 3), required=True)
    ev.add_argument("--scenarios", type=Path, nargs="+", required=True,
                    help="scenario files, or folders of them")
    ev.add_argument("--seeds", type=int, nargs="+", help="evaluation seeds (default 1..10)")
    ev.add_argument("--report", type=Path, required=True, metavar="DIR")
    ev.add_argument("--workers", type=int, default=2, help="parallel runs (default 2)")
    ev.add_argument("--vehicle", nargs="+", default=[], metavar="SECTION.NAME=VALUE",
                    help="truck parameter overrides for every run, e.g. controller.em_share=1.0")
    ev.add_argument("--calibration", type=Path, help="ECU calibration to evaluate (default: shipped)")
    st = sub.add_parser("structure", help="structural analysis of the truck model with the Fault "
                        "Diagnosis Toolbox: MSOs, isolability, sensor placement, and the tests "
                        "checked against the decision structure (off-board design tool)")
    st.add_argument("--system", type=int, choices=(1, 2, 3), required=True,
                    help="diagnosis system (spec 4.4): 1, 2 or 3")
    st.add_argument("--plot", type=Path, metavar="DIR", help="write the structure, MSO-size and "
                    "isolability figures (PNG) into DIR")
    st.add_argument("--json", type=Path, metavar="OUT.json", help="write the analysis")
    st.add_argument("--structure", type=Path, help="structural model (default: shipped)")
    st.add_argument("--calibration", type=Path, help="ECU calibration (default: shipped)")
    return parser


def _structure(args) -> int:
    # an off-board design tool: only it needs faultdiagnosistoolbox, never the ECU at run time
    from ecu_diag.structure import load_structure
    from ecu_diag.structure.analysis import analyse_system, sensor_placement
    from ecu_diag.structure.report import format_text, write_plots
    if args.json and not args.json.parent.exists():
        raise ValueError(f"--json {args.json}: folder {args.json.parent} does not exist")
    spec = load_structure(args.structure)
    result = analyse_system(spec, args.system, load_calibration(args.calibration))
    result["sensor_placement"] = sensor_placement(spec)
    print(format_text(result, result["sensor_placement"]))
    if args.plot:
        for path in write_plots(spec, result, args.plot):
            print(f"  figure: {path}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0 if result["consistent"] else 1


def _evaluate(args) -> int:
    from evaluation.evaluate import EVALUATION_SEEDS, SYSTEM_FAULTS, evaluate
    from evaluation.progress import ProgressBar
    for system in args.systems:
        if system not in SYSTEM_FAULTS:
            raise ValueError(f"--systems: no diagnosis system {system}; "
                             f"available: {', '.join(map(str, SYSTEM_FAULTS))}")
    for p in args.scenarios:
        if not p.exists():
            raise ValueError(f"--scenarios: {p}: no such file or folder")
    seeds = tuple(args.seeds) if args.seeds else EVALUATION_SEEDS
    vehicle: dict = {}
    for item in args.vehicle:
        key, sep, value = item.partition("=")
        section, dot, name = key.partition(".")
        if not (sep and dot and section and name):
            raise ValueError(f"--vehicle {item}: expected SECTION.NAME=VALUE")
        try:
            vehicle.setdefault(section, {})[name] = float(value)
        except ValueError:
            raise ValueError(f"--vehicle {item}: {value!r} is not a number") from None
    rows = evaluate(args.systems, args.scenarios, seeds, args.report,
                    ProgressBar("evaluation runs"), args.workers, vehicle, args.calibration)
    fa = sum(r["false_alarm"] for r in rows)
    print(f"{len(rows)} runs, {fa} with a false alarm; report in {args.report}/report.md")
    return 0


def _calibrate(args) -> int:
    # an off-board tool: it runs the plant through the test bench, the ECU never does
    from evaluation.calibrate import CALIBRATION_SEEDS, calibrate
    seeds = tuple(args.seeds) if args.seeds else CALIBRATION_SEEDS
    values = calibrate(args.system, seeds, args.calibration, show_progress=True)
    for test, (nu, J) in values.items():
        print(f"system {args.system} {test}: nu = {min(nu):.4g}..{max(nu):.4g} by gear, J = {J:.6g}")
    print(f"written to {args.calibration or 'ecu_diag/data/calibration.toml'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command in ("calibrate", "evaluate"):
        try:
            return _calibrate(args) if args.command == "calibrate" else _evaluate(args)
        except (CalibrationError, OSError, ValueError) as exc:   # ScenarioError is one
            print(f"ecu-diag: error: {exc}", file=sys.stderr)
            return 2
    if args.command == "structure":
        try:
            return _structure(args)
        except (CalibrationError, OSError, ValueError) as exc:   # StructureError is one
            print(f"ecu-diag: error: {exc}", file=sys.stderr)
            return 2
    from ecu_diag.ecu import Ecu
    from ecu_diag.live import run_live
    from truckbus.bus import BusError, open_bus
    from ecu_diag.replay import LogError, replay
    from ecu_diag.systems import SystemNotBuilt
    try:
        db = load_database(args.dbc)
        cal = load_calibration(args.calibration)
        if args.report and not args.report.parent.exists():
            raise LogError(f"{args.report}: folder {args.report.parent} does not exist")
        ecu = Ecu(db, cal, args.system)
        if args.command == "run":
            bus = open_bus(args.interface, args.channel, args.bitrate)
            print(f"ecu-diag: system {args.system} on {args.interface or 'default'} "
                  f"{args.channel or ''}", file=sys.stderr, flush=True)
            report = run_live(ecu, bus, args.stop_after_idle, cal,
                              f"{args.interface}:{args.channel}")
        else:
            report = replay(ecu, db, args.log)
    except (DbcError, CalibrationError, BusError, LogError, OSError, SystemNotBuilt) as exc:
        print(f"ecu-diag: error: {exc}", file=sys.stderr)
        return 2
    text = json.dumps(report, indent=2)
    if args.report:
        args.report.write_text(text + "\n")
    _print(report)
    if args.command == "replay" and report["replay"]["equal"] is False:
        return 1
    return 0


def _print(r: dict) -> None:
    h = r["health"]
    print(f"ecu-diag: system {r['system']}, {r['ticks']} ticks "
          f"({r['first_tick']}..{r['last_tick']}), {r['frames_sent']} frames sent")
    print("  refused frames: " + ", ".join(f"{k} {h[k]}" for k in
                                          ("unknown_id", "bad_dlc", "bad_crc", "bad_counter",
                                           "out_of_range")) + f"; timeouts {h['timeouts']}")
    for d in r["dtcs"]:
        ev = ", ".join(f"{e['event']} at {e['time_s']} s" for e in d["events"])
        print(f"  DTC {d['uds']} ({d['description']}): status {d['status']}, {ev}")
    if not r["dtcs"]:
        print("  no DTC")
    if "replay" in r:
        c = r["replay"]
        verdict = {True: "equal", False: "DIFFERENT", None: "nothing to compare"}[c["equal"]]
        print(f"  replay: {c['regenerated_ecu_frames']} ECU frames regenerated, "
              f"{c['logged_ecu_frames']} in the log: {verdict}")


if __name__ == "__main__":
    sys.exit(main())
