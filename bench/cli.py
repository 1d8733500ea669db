"""truck-bench: the off-board tools' command line (a thin shell over the bench library).

The same sub-commands answer as ``ecu-diag calibrate|evaluate|structure``: the ECU's
command line hands them here without loading any of this for ``run`` or ``replay``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

from ecu_diag.calibration import DEFAULT as SHIPPED_CALIBRATION
from ecu_diag.calibration import CalibrationError, load_calibration
from ecu_diag.core import CORES
from ecu_diag.off_board import OFF_BOARD as ECU_DIAG_COMMANDS     # ecu-diag forwards them
from truckbus.bus import BusError


def _system(p: argparse.ArgumentParser) -> None:
    p.add_argument("--system", type=int, choices=(1, 2, 3), required=True,
                   help="diagnosis system (spec 4.4): 1, 2 or 3")


def build_parser(prog: str = "truck-bench", only: set[str] | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog, description="Off-board bench of the hybrid truck's diagnosis: calibration, "
        "evaluation, structural analysis, the three-process closed loop, generated docs.")
    sub = parser.add_subparsers(dest="command", required=True)

    def add(name: str, help_: str):
        if only is None or name in only:
            return sub.add_parser(name, help=help_, description=help_)
        return argparse.ArgumentParser(add_help=False)      # not offered under this prog

    cal = add("calibrate", ECU_DIAG_COMMANDS["calibrate"])
    _system(cal)
    cal.add_argument("--seeds", type=int, nargs="+",
                     help="calibration seeds (default 1001..1005); of a robust system, design "
                          "draws (default 0..39) of bench/data/envelope_narrow.toml, with the road "
                          "on board of bench/data/envelope.toml")
    where = cal.add_mutually_exclusive_group(required=True)
    where.add_argument("--calibration", type=Path, metavar="FILE",
                       help="calibration to compute the residuals with and to update (created "
                            "from the shipped one if it does not exist)")
    where.add_argument("--shipped", action="store_true",
                       help="update the package's own ecu_diag/data/calibration.toml")
    cal.add_argument("--workers", type=int, default=2, help="parallel runs (default 2)")

    ev = add("evaluate", ECU_DIAG_COMMANDS["evaluate"])
    what = ev.add_mutually_exclusive_group(required=True)
    what.add_argument("--plan", type=Path, metavar="FILE",
                      help="evaluation plan: [[study]] tables (plans/*.toml; docs/evaluation.md)")
    what.add_argument("--scenarios", type=Path, nargs="+",
                      help="scenario files, or folders of them (with --systems, --seeds)")
    ev.add_argument("--systems", type=int, nargs="+", choices=(1, 2, 3),
                    help="systems to run the --scenarios for")
    ev.add_argument("--seeds", type=int, nargs="+", help="evaluation seeds of --scenarios "
                    "(default 1..10)")
    ev.add_argument("--report", type=Path, required=True, metavar="DIR",
                    help="report folder; its rows/ are kept, so a run resumes where it stopped")
    ev.add_argument("--restart", action="store_true",
                    help="discard the rows already in --report and run everything again")
    ev.add_argument("--workers", type=int, default=2, help="parallel runs here (default 2)")
    ev.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                    help="run the jobs on this running Dask scheduler instead")
    ev.add_argument("--vehicle", nargs="+", default=[], metavar="SECTION.NAME=VALUE",
                    help="truck parameter overrides for every run of --scenarios, "
                         "e.g. controller.em_share=1.0")
    ev.add_argument("--calibration", type=Path, help="ECU calibration to evaluate (default: shipped)")
    ev.add_argument("--core", choices=CORES, default="c",
                    help="the ECUs' diagnosis core: the C core (c, double: the default; each run "
                         "in one call a system), its float32 build (c-float), both built for the "
                         "calibration, or the Python reference tick by tick (python)")
    ev.add_argument("--figures", action="store_true",
                    help="also draw the figures of each scenario's first run (residuals, "
                         "test quantities, candidates: like the spec's Figures 4.7-4.9); the "
                         "delay and detectability figures are always drawn")
    rp = add("report", "write report.json, report.md and report.html of an evaluation folder "
             "again from its rows (also while the evaluation runs, or after it was stopped)")
    rp.add_argument("dir", type=Path, metavar="DIR")

    st = add("structure", ECU_DIAG_COMMANDS["structure"])
    st.add_argument("--system", type=int, choices=(1, 2, 3),
                    help="diagnosis system (spec 4.4): 1, 2 or 3")
    st.add_argument("--concepts", action="store_true",
                    help="instead: every system's sensor set on each vehicle concept (spec 2.1), "
                         "side by side (bench/data/concepts.toml)")
    st.add_argument("--road", default="known", metavar="known|unknown",
                    help="with --system: the spec's flat road with a known mass (known, the "
                         "default), or the road grade and the load unknown (unknown; structure.toml "
                         "[road]), with the placement of the candidate road signals")
    st.add_argument("--road-analysis", action="store_true",
                    help="instead: every system under both road assumptions and the road signals' "
                         "placement (docs/structure.md)")
    st.add_argument("--plot", type=Path, metavar="DIR", help="write the structure, MSO-size and "
                    "isolability figures (PNG) into DIR")
    st.add_argument("--json", type=Path, metavar="OUT.json", help="write the analysis")
    st.add_argument("--structure", type=Path, help="structural model (default: shipped)")
    st.add_argument("--calibration", type=Path, help="ECU calibration (default: shipped)")

    from bench.tester import add_arguments as tester_arguments
    tester_arguments(add("tester", ECU_DIAG_COMMANDS["tester"]))
    from bench.view.server import add_arguments as view_arguments
    view_arguments(add("view", "the diagnosis on the bus, live in a browser: plant signals, "
                       "T/J against the thresholds, candidates, DTCs, bus health (docs/view.md)"))
    add("loop", "hub, ECU and plant as three processes on this machine (the arguments "
        "after -- go to plant-sim run); see python -m bench.closed_loop --help")
    cx = add("complexity", "run-time complexity of the diagnosis systems (spec 4.6.1): tests, "
             "states and the step's cost on one recorded stream")
    cx.add_argument("--seconds", type=float, default=300.0, help="simulated seconds of FTP75")
    cx.add_argument("--json", type=Path, metavar="FILE", help="write the figures there too")
    eq = add("equivalence", "the C core's double and float32 builds against the Python "
             "reference on every scenarios/paper run (seeds 1-3) and 10 fault-free FTP75 runs, "
             "tick for tick (docs/core.md)")
    eq.add_argument("--report", type=Path, required=True, metavar="DIR",
                    help="report folder; its rows/ are kept, so a run resumes where it stopped")
    eq.add_argument("--workers", type=int, default=2, help="parallel runs (default 2)")
    eq.add_argument("--calibration", type=Path, help="ECU calibration (default: shipped)")
    dc = add("docs", "regenerate the result tables of README.md and docs/*.md from docs/results/")
    dc.add_argument("--evaluation", type=Path, metavar="REPORT.json",
                    help="copy this ecu-diag evaluate report to docs/results/evaluation.json first")
    dc.add_argument("--robustness", type=Path, metavar="REPORT.json",
                    help="copy this evaluate report of plans/robustness.toml to "
                         "docs/results/robustness.json first")
    dc.add_argument("--road", type=Path, metavar="REPORT.json",
                    help="copy this evaluate report of plans/road.toml to docs/results/road.json first")
    dc.add_argument("--benchmarks", type=Path, metavar="DIR",
                    help="collect the --json files of make bench in DIR into "
                         "docs/results/benchmarks.json first")
    dc.add_argument("--firmware", type=Path, metavar="FILE",
                    help="copy this benchmarks/bench_firmware.py --json record to "
                         "docs/results/firmware.json first")
    dc.add_argument("--equivalence", type=Path, metavar="REPORT.json",
                    help="copy the summary of this truck-bench equivalence report to "
                         "docs/results/equivalence.json first")
    dc.add_argument("--vehicles", type=Path, metavar="FILE",
                    help="copy this benchmarks/bench_vehicles.py --json record to "
                         "docs/results/vehicles.json first")
    dc.add_argument("--check", action="store_true",
                    help="write nothing; exit 1 naming the page whose tables differ from docs/results/")
    dc.add_argument("--root", type=Path, help="the checkout (default: the one this bench is in)")
    return parser


def _view(args) -> int:
    from bench.view.server import run
    return run(args)


def _tester(args) -> int:
    from bench.tester import run
    return run(args)


def _structure(args) -> int:
    from bench.structure import load_structure
    from bench.structure.analysis import analyse_system, sensor_placement
    from bench.structure.report import format_text, write_plots
    if args.json and not args.json.parent.exists():
        raise ValueError(f"--json {args.json}: folder {args.json.parent} does not exist")
    if [args.system is not None, args.concepts, args.road_analysis].count(True) != 1:
        raise ValueError("structure: give one of --system N, --concepts, --road-analysis")
    spec = load_structure(args.structure)
    if args.road != "known" or args.road_analysis:
        return _structure_road(args, spec)
    if args.concepts:
        from bench.structure.concepts import compare, format_comparison, load_concepts
        if args.plot:
            raise ValueError("--plot draws one system's model: leave it out with --concepts")
        result = compare(spec, load_concepts())
        print(format_comparison(result), end="")
        if args.json:
            args.json.write_text(json.dumps(result, indent=1) + "\n")
        return 0
    result = analyse_system(spec, args.system, load_calibration(args.calibration))
    result["sensor_placement"] = sensor_placement(spec)
    print(format_text(result, result["sensor_placement"]))
    if args.plot:
        for path in write_plots(spec, result, args.plot):
            print(f"  figure: {path}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0 if result["consistent"] else 1


def _structure_road(args, spec) -> int:
    """``--road unknown`` of one system, or ``--road-analysis`` of all of them."""
    from bench.structure.road import ROADS, assess, road_analysis, road_placement, road_signals
    from bench.structure.report import format_road_analysis, format_road_text
    if args.road not in ROADS:
        raise ValueError(f"--road {args.road}: expected known (flat road, known mass) or unknown "
                         "(road grade and load unknown)")
    if args.plot or args.concepts:
        raise ValueError("--plot and --concepts take the flat road: leave out --road and --road-analysis")
    if args.road_analysis:
        result = road_analysis(spec, load_calibration(args.calibration))
        print(format_road_analysis(result), end="")
    else:
        result = assess(spec, args.system, load_calibration(args.calibration), args.road)
        result["placement"] = road_placement(spec, args.system)
        result["road_signals"] = road_signals(spec)
        print(format_road_text(result, result["placement"], result["road_signals"]))
    if args.json:
        args.json.write_text(json.dumps(result, indent=1) + "\n")
    return 0


def _vehicle_overrides(items: list[str]) -> dict:
    vehicle: dict = {}
    for item in items:
        key, sep, value = item.partition("=")
        section, dot, name = key.partition(".")
        if not (sep and dot and section and name):
            raise ValueError(f"--vehicle {item}: expected SECTION.NAME=VALUE")
        try:
            vehicle.setdefault(section, {})[name] = float(value)
        except ValueError:
            raise ValueError(f"--vehicle {item}: {value!r} is not a number") from None
    return vehicle


def _evaluate(args) -> int:
    from bench.evaluate import evaluate
    from bench.plan import EVALUATION_SEEDS, load_plan, simple_study
    from plant_sim.progress import ProgressBar
    if args.plan:
        if args.systems or args.seeds or args.vehicle:
            raise ValueError("--plan: the plan gives systems, seeds and vehicles; "
                             "--systems, --seeds and --vehicle go with --scenarios")
        studies = load_plan(args.plan)
    else:
        if not args.systems:
            raise ValueError("--scenarios: give the --systems to run them for")
        for p in args.scenarios:
            if not p.exists():
                raise ValueError(f"--scenarios: {p}: no such file or folder")
        seeds = tuple(args.seeds) if args.seeds else EVALUATION_SEEDS
        studies = [simple_study(args.systems, args.scenarios, seeds,
                                _vehicle_overrides(args.vehicle))]
    try:
        bar = ProgressBar("plant runs", piped_lines=True)
        rows, failures = evaluate(studies, args.report, bar, args.workers, args.calibration,
                                  args.scheduler, args.restart, args.core, args.figures)
    except KeyboardInterrupt:
        try:
            ids = json.loads((args.report / "jobs.json").read_text())["jobs"]
        except (OSError, ValueError, KeyError):
            ids = []
        kept = sum((args.report / "rows" / f"{i}.json").is_file() for i in ids)
        print(f"{sys.argv[0].rsplit('/', 1)[-1]}: interrupted; the rows of {kept} finished "
              f"plant runs are kept in {args.report}/rows: run the same command to resume",
              file=sys.stderr)
        return 130
    from bench.report import applicable
    skipped = len(rows) - len(applicable(rows))
    rows = applicable(rows)
    fa = sum(r["false_alarm"] for r in rows)
    wrong = sum(bool(r["wrong_dtcs"]) for r in rows)
    if skipped:
        print(f"{skipped} rows not applicable (a system on a vehicle of another concept), not run")
    print(f"{len(rows)} runs ({len({r['job'] for r in rows})} plant runs), {fa} with a false "
          f"alarm, {wrong} with a wrong DTC, {len(failures)} plant runs failed; report in "
          f"{args.report}/report.md")
    if failures:
        print(f"{len(failures)} runs failed (listed in report.md); run again to retry them",
              file=sys.stderr)
        return 1
    return 0


def _report(args) -> int:
    """report.md again from the rows in DIR/rows: also of an evaluation that is still
    running or was stopped (its report then covers the runs done so far)."""
    from bench.report import write_report
    rows_dir, meta_path = args.dir / "rows", args.dir / "jobs.json"
    if not meta_path.is_file():
        raise ValueError(f"{meta_path}: no such file (run truck-bench evaluate --report {args.dir})")
    try:
        meta = json.loads(meta_path.read_text())
        rows = []
        for job in meta["jobs"]:                     # in the evaluation's order
            f = rows_dir / f"{job}.json"
            if f.is_file():
                rows += json.loads(f.read_text())
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise ValueError(f"{args.dir}: not an evaluation folder: {exc}") from None
    if not rows:
        raise ValueError(f"{rows_dir}: no rows yet")
    failures_path = args.dir / "failures.json"
    failures = json.loads(failures_path.read_text()) if failures_path.is_file() else []
    (args.dir / "report.json").write_text(json.dumps(rows, indent=1) + "\n")
    write_report(rows, failures, args.dir, meta["calibration_seeds"])
    print(f"{len(rows)} rows of {len({r['job'] for r in rows})} of {len(meta['jobs'])} plant "
          f"runs: written {args.dir}/report.json, report.md and report.html")
    return 0


def _calibrate(args) -> int:
    from bench.calibrate import CALIBRATION_SEEDS, DESIGN_DRAWS, MODES, calibrate, mode
    path = Path(str(SHIPPED_CALIBRATION)) if args.shipped else args.calibration
    if not path.exists():
        if not path.parent.is_dir():
            raise ValueError(f"--calibration {path}: folder {path.parent} does not exist")
        shutil.copyfile(str(SHIPPED_CALIBRATION), path)
        print(f"{path}: created from the shipped calibration")
    cal = load_calibration(path)           # a bad file fails here, before any run
    (nu_key, _), envelope = MODES[mode(cal, args.system)]
    seeds = tuple(args.seeds) if args.seeds else (CALIBRATION_SEEDS if envelope is None else DESIGN_DRAWS)
    values = calibrate(args.system, seeds, path, show_progress=True, workers=args.workers)
    for test, (nu, J) in values.items():
        print(f"system {args.system} {test}: {nu_key} = "
              f"{min(nu):.4g}..{max(nu):.4g} by gear, J = {J:.6g}")
    print(f"written to {path}")
    return 0


def _complexity(args) -> int:
    from bench.complexity import measure
    rows = measure(seconds=args.seconds)
    for row in rows:
        print(row)
    if args.json:
        from bench.docs import write_figures
        write_figures(args.json, "complexity", {"seconds": args.seconds, "rows": rows})
    return 0


def _equivalence(args) -> int:
    from bench.equivalence import run
    from plant_sim.progress import ProgressBar
    summary, failures = run(args.report, args.workers, ProgressBar("plant runs", piped_lines=True),
                            args.calibration)
    for s in summary:
        print(f"system {s['system']}: {s['runs']} runs, {s['ticks']} ticks; double: largest "
              f"relative difference {s['double_max_rel']:.3g}, {s['double_same']} runs the same "
              f"on every tick; float32: {s['float_same_dtcs']} the same DTCs, "
              f"{s['float_same_final']} the same final candidates, alarm onsets C - Python "
              f"{s['onset_diffs']} (ticks: runs), {s['candidate_ticks']} ticks with other "
              f"candidates, largest |d(T/J)| {s['max_dTJ'][0]:.3g} ({s['max_dTJ'][1]} at T/J "
              f"{s['max_dTJ'][2]:.4g})")
    print(f"report in {args.report}/report.json")
    if failures:
        print(f"{len(failures)} runs failed (in {args.report}/failures.json); run again to "
              "retry them", file=sys.stderr)
        return 1
    return 0


def _docs(args) -> int:
    from bench.docs import run
    return run(args.root, args.evaluation, args.benchmarks, args.check, args.robustness,
               args.firmware, args.equivalence, args.vehicles, args.road)


def main(argv: list[str] | None = None, prog: str = "truck-bench") -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] == "loop":          # its own parser: everything after -- is the plant's
        from bench.closed_loop import main as loop_main
        return loop_main(argv[1:])
    only = set(ECU_DIAG_COMMANDS) if prog == "ecu-diag" else None
    args = build_parser(prog, only).parse_args(argv)
    commands = {"calibrate": _calibrate, "evaluate": _evaluate, "report": _report,
                "structure": _structure, "complexity": _complexity, "docs": _docs,
                "equivalence": _equivalence, "tester": _tester, "view": _view}
    try:
        return commands[args.command](args)
    except (CalibrationError, OSError, ValueError, BusError) as exc:   # and ScenarioError, StructureError
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
