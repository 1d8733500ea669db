"""plant-sim: the truck plant simulator's command line (a thin shell over the library)."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from plant_sim.cycles import CycleError
from plant_sim.params import ParameterError
from plant_sim.scenario import ScenarioError, from_cycle, load_scenario
from plant_sim.signals import TRUE_SIGNALS
from truckbus.bus import BusError, open_bus
from truckbus.dbc import DbcError


class UsageError(ValueError):
    """Options that do not go together; the message says which and why."""


USER_ERRORS = (ScenarioError, CycleError, ParameterError, OSError, DbcError, UsageError)


def _positive(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not x > 0:
        raise argparse.ArgumentTypeError(f"expected a duration > 0 s, got {text}")
    return x


def _seed(text: str) -> int:
    if not text.isdigit():
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}")
    return int(text)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="plant-sim",
        description="Simulate the 40 t parallel-hybrid truck at 80 Hz: driver, energy "
                    "management, powertrain, faults and noisy sensors.")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scenario file or a drive cycle",
                         description="Run SCENARIO.toml, or --cycle without a file.")
    run.add_argument("scenario", nargs="?", type=Path, help="scenario file (TOML)")
    run.add_argument("--cycle", help="ftp75, eudc or a CSV file (time_s,speed_kmh[,slope_percent])")
    run.add_argument("--seed", type=_seed, help="noise seed (overrides the scenario's)")
    run.add_argument("--duration", type=_positive, metavar="S",
                     help="stop after S simulated seconds (default: the whole cycle)")
    run.add_argument("--out", type=Path, metavar="RUN.csv", help="every tick, every signal")
    run.add_argument("--summary", type=Path, metavar="SUMMARY.json", help="run summary")
    run.add_argument("--plot", type=Path, metavar="RUN.png", help="figure of the run")
    run.add_argument("--quiet", action="store_true", help="no progress bar or summary text")
    run.add_argument("-i", "--interface", help="publish each tick on this python-can interface "
                     "(remote, socketcan, virtual, ...)")
    run.add_argument("-c", "--channel", help="python-can channel, e.g. ws://127.0.0.1:54701/ or vcan0")
    run.add_argument("-b", "--bitrate", type=int, help="bitrate for interfaces that set one")
    run.add_argument("--realtime", action="store_true",
                     help="pace the ticks at 80 Hz by wall clock and count deadline misses")
    run.add_argument("--log", type=Path, metavar="RUN.log",
                     help="write the plant's frames in candump -L format (simulation time)")
    run.add_argument("--dbc", type=Path, help="CAN database (default dbc/truck.dbc)")
    run.add_argument("--vehicle", metavar="VEHICLE",
                     help="a shipped vehicle (plant-sim vehicles) or a vehicle file (TOML); "
                          "overrides the scenario's (default: truck)")
    sub.add_parser("vehicles", help="list the shipped vehicles: concept and models")
    sub.add_parser("signals", help="list the signals of a tick with their units")
    hub = sub.add_parser("hub", help="local CAN hub for several processes (python-can-remote "
                         "server on 127.0.0.1)")
    hub.add_argument("--port", type=int, default=54701, help="TCP port (0: any free port)")
    hub.add_argument("--log", type=Path, metavar="FILE", help="log every frame, candump -L format")
    load = sub.add_parser("busload", help="bus load of the DBC's schedule at 250 and 500 kbit/s")
    load.add_argument("--dbc", type=Path, help="CAN database (default dbc/truck.dbc)")
    load.add_argument("--dtcs", type=_at_least(0, int), default=0, metavar="N",
                      help="add DM1 by TP.BAM with N active DTCs (10: every DTC of the shipped "
                           "calibration)")
    load.add_argument("--tester-period", type=_at_least(0.0, float), default=0.0, metavar="S",
                      help="add a UDS tester's request and response every S seconds")
    return parser


def _at_least(lowest, kind):
    def parse(text: str):
        try:
            x = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not (x >= lowest and math.isfinite(x)):
            raise argparse.ArgumentTypeError(f"must be a finite number >= {lowest}, got {text}")
        return x
    return parse


def _scenario(args, parser):
    if (args.scenario is None) == (args.cycle is None):
        parser.error("run: give either SCENARIO.toml or --cycle, not both or neither")
    if args.scenario is not None:
        sc = load_scenario(args.scenario)
        if args.duration is not None:
            if args.duration > sc.cycle.duration_s:
                raise ScenarioError(f"--duration: {args.duration} s is longer than the cycle "
                                    f"({sc.cycle.duration_s} s)")
            late = [f.name for f in sc.faults if f.start_s >= args.duration]
            if late:
                raise ScenarioError(f"--duration: {args.duration} s ends before fault {late[0]}")
            sc.duration_s = args.duration
        if args.seed is not None:
            sc.seed = args.seed
    else:
        sc = from_cycle(args.cycle, seed=args.seed or 0, duration_s=args.duration)
    if args.vehicle is not None:
        sc.vehicle_file = args.vehicle
        try:
            sc.parameters()
        except ScenarioError as exc:
            raise ScenarioError(f"--vehicle {args.vehicle}: {exc}") from None
    return sc


def _run(args, parser) -> int:
    started = time.perf_counter()
    from plant_sim.progress import ProgressBar
    from plant_sim.simulator import Simulator
    from plant_sim.summary import summarize

    if args.realtime and not (args.interface or args.channel or args.log):
        raise UsageError("--realtime paces the frames on a bus: it needs -i/-c (or --log)")
    sc = _scenario(args, parser)
    for target in (args.out, args.summary, args.plot):
        if target is not None and not target.parent.exists():
            raise ScenarioError(f"{target}: folder {target.parent} does not exist")
    for target in (args.log,):
        if target is not None and not target.parent.exists():
            raise ScenarioError(f"{target}: folder {target.parent} does not exist")
    sim = Simulator(sc)
    bar = ProgressBar(f"{sc.name}") if not args.quiet else None
    with BusOutput(args, sim) as out:
        result = sim.run(progress=bar, on_tick=out.on_tick if out.active else None)
    summary = summarize(result, sim.vehicle.engine.rho_fuel)
    summary.update(out.figures())
    if args.out:
        from plant_sim.output import write_csv
        write_csv(result, args.out)
    # the command up to its summary: the simulation, its frames, the bus opened and closed,
    # the CSV (wall_time_s is the simulation loop's alone, frames included)
    summary["command_wall_time_s"] = round(time.perf_counter() - started, 3)
    if args.summary:
        args.summary.write_text(json.dumps(summary, indent=2) + "\n")
    if args.plot:
        from plant_sim.plot import plot_run
        plot_run(result, args.plot)
    if not args.quiet:
        _print_summary(summary)
    if out.active and out.lost:
        print(f"plant-sim: error: {out.lost}; the run went on without it, its summary is "
              f"written", file=sys.stderr)
        return 2
    return 0


class BusOutput:
    """Publishes ticks on a bus and/or a log (``plant-sim run -i/-c``, ``--log``)."""

    def __init__(self, args, sim):
        self.active = bool(args.interface or args.channel or args.log)
        self.bus = self.log = self.pacer = None
        if not self.active:
            return
        import can

        from truckbus.bus import lost_bus_errors
        self.errors = lost_bus_errors()            # a bus that went away
        from truckbus.dbc import load_database
        from plant_sim.publisher import Pacer, Publisher
        self.publisher = Publisher(load_database(args.dbc), sim.names, sim.sensor_names)
        self.dt = sim.dt
        if args.realtime:
            self.pacer = Pacer(sim.dt)
        if args.interface or args.channel:
            self.bus = open_bus(args.interface, args.channel, args.bitrate, send_only=True)
            self.source = f"{args.interface or 'default'}:{args.channel or ''}"
        self.lost: str | None = None        # why the bus went away mid-run, if it did
        if args.log:
            self.log = can.CanutilsLogWriter(args.log, channel="can0")
        self.frames = 0

    def on_tick(self, k: int, row) -> None:
        if not (self.bus or self.log):
            return                          # the bus is lost and there is no log
        if self.pacer:
            self.pacer.wait(k)
        for f in self.publisher.frames(k, row[0], row):
            if self.bus:
                try:
                    self.bus.send(f)
                except self.errors as exc:          # the hub killed, the interface gone
                    self.lost = f"lost the bus {self.source} at tick {k}: {exc}"
                    self._close_bus()
                    if not self.log:
                        return
            if self.log:
                self.log.on_message_received(f)
            self.frames += 1

    def figures(self) -> dict:
        if not self.active:
            return {}
        out = {"frames_sent": self.frames, "bus_lost": self.lost}
        if self.pacer:
            out["deadline_misses_over_5ms"] = self.pacer.misses
            out["worst_lateness_ms"] = round(self.pacer.worst_s * 1000, 3)
        return out

    def __enter__(self):
        return self

    def _close_bus(self) -> None:
        from truckbus.bus import close_lost
        bus, self.bus = self.bus, None
        close_lost(bus)

    def __exit__(self, *exc):
        if self.bus:
            self._close_bus()
        if self.log:
            self.log.stop()
        return False


def _print_summary(s: dict) -> None:
    e = s["energy_MJ"]
    print(f"{s['scenario']} ({s['cycle']}, seed {s['seed']}): {s['sim_time_s']:.1f} s, "
          f"{s['distance_km']:.2f} km")
    per_100km = s["fuel_l_per_100km"]
    fuel = f"{per_100km:.1f} l/100 km" if per_100km is not None else "not applicable (no distance driven)"
    print(f"  fuel            {fuel} ({s['fuel_kg']:.2f} kg)")
    print(f"  speed error     RMS {s['rms_speed_error_kmh']:.2f} km/h, "
          f"max {s['max_speed_error_kmh']:.2f} km/h (full pedal {s['full_pedal_fraction']:.1%} of ticks)")
    print(f"  SoC             final {s['final_soc']:.3f}, min {s['min_soc']:.3f}, "
          f"max {s['max_soc']:.3f}")
    print(f"  energy balance  in {e['in']:.1f} MJ, out {e['out']:.1f} MJ, "
          f"error {e['relative_error']:+.3%}")
    factor = s["realtime_factor"]
    print(f"  speed           {s['wall_time_s']:.1f} s wall in the simulation and its frames"
          + (f", {factor:.0f}x real time" if factor is not None else "")
          + f"; {s['command_wall_time_s']:.1f} s for the whole command")
    if "frames_sent" in s:
        print(f"  bus             {s['frames_sent']} frames sent", end="")
        if "deadline_misses_over_5ms" in s:
            print(f", {s['deadline_misses_over_5ms']} ticks more than 5 ms late "
                  f"(worst {s['worst_lateness_ms']} ms)", end="")
        print()


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "hub":
            from plant_sim.hub import run_hub
            return run_hub(args.port, args.log)
        if args.command == "busload":
            from truckbus.busload import report
            from truckbus.dbc import load_database
            print(report(load_database(args.dbc), args.dtcs, args.tester_period))
            return 0
        if args.command == "vehicles":
            from plant_sim.vehicle import describe, shipped
            for name in shipped():
                print(describe(name))
            return 0
        if args.command == "signals":
            from plant_sim.sensors import load_sensor_specs
            for name, unit, what in TRUE_SIGNALS:
                print(f"{name:18} {unit:8} {what}")
            for name, spec in load_sensor_specs()[1].items():
                print(f"{name + '_sens':18} {spec.unit:8} measured {spec.signal} (sensor {name})")
            return 0
        return _run(args, parser)
    except (*USER_ERRORS, BusError) as exc:
        print(f"plant-sim: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("plant-sim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
