"""Benchmark: the C core on the Cortex-M4F, per diagnosis system -- flash and RAM of the
core's objects, the stack of a tick, and instructions per tick, on the target under QEMU
and on the host under callgrind, and the step's time on the host. Targets: System 3's step
<= 10 000 instructions on the Cortex-M4 (Com's frames come on top, reported beside it);
the step's p99 on the host <= 5 us.

- Sizes: the core's objects built for the target (``make firmware-objects``: the strict
  flags of ``make firmware``): Com, the codec, the calibration, the shared step and the
  system's own object; flash is .text + .rodata, RAM .data + .bss (the core keeps no
  state of its own). The linker's --gc-sections drops what a system does not call, so
  these are upper bounds. The state the application keeps for it (the system's, Com's,
  two ticks and the outputs) is read from the image's symbols.
- Stack: the deepest path of the core's static frames (-fstack-usage,
  -fcallgraph-info=su) from ``systemN_step`` and from ``com_receive_records``, the two
  calls of a tick; the larger is the tick's. Library routines (libgcc's soft double, libm) have no
  frame in the graph and are listed, so the figure is a lower bound by theirs; the
  reporting call (a function pointer) is the application's.
- Instructions: ``core_systemN_cost.elf`` under ``qemu-system-arm -icount shift=0`` (one
  instruction per ns of virtual time) reads SysTick on the 25 MHz core clock around each
  step and each frame's com_receive_records: 40 instructions a count. callgrind counts the host
  float build's x86 instructions in ``systemN_step`` less its reporting call (the program's
  printing), as a mean per tick.
- Time on the host: ``core_systemN_cost_host`` (the float build with -DCORE_COST) reads
  CLOCK_MONOTONIC around each step; p50 and p99 of each run, the median of ``--repeat``
  runs (target: p99 <= 5 us).

The input is a recorded fault run's frames: ``--frames FILE`` (python -m ecu_diag.core.frames),
or 70 s of FTP75 with +20 V on U_batt sensor a from 30 s, recorded here.
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from bench.docs import write_figures

ROOT = Path(__file__).resolve().parent.parent
FIRMWARE = ROOT / "out" / "firmware"
OBJ = FIRMWARE / "obj"
QEMU = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-icount", "shift=0",
        "-semihosting-config", "enable=on,target=native"]
INSTRUCTIONS_PER_COUNT = 40            # 1 ns an instruction, 25 MHz SysTick
COMMON = ("com", "truck", "e2e", "calibration", "equations", "isolation", "diagnosis", "truck_model")
DYNAMIC = ("dynamic",)                 # what the wheel-torque balances of Systems 2 and 3 share
SCENARIO = ('name = "u_batt_a_at_30s"\ncycle = "ftp75"\nduration_s = 70.0\nseed = 1\n\n'
            '[[faults]]\nname = "f_U_batt_sens_a"\nstart_s = 30.0\nmagnitude = 20.0\n')


def _run(argv: list[str], cwd: Path, **kw) -> subprocess.CompletedProcess:
    p = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, **kw)
    if p.returncode != 0:
        sys.exit(f"bench_firmware: {' '.join(map(str, argv[:3]))} ...: {p.stderr.strip()[-300:]}")
    return p


def record(folder: Path) -> Path:
    (folder / "fault.toml").write_text(SCENARIO)
    _run([sys.executable, "-m", "plant_sim", "run", "fault.toml", "--log", "run.log", "--quiet"],
         folder)
    _run([sys.executable, "-m", "ecu_diag.core.frames", "run.log", "frames.bin"], folder)
    return folder / "frames.bin"


def objects(system: int) -> list[str]:
    return [*COMMON, *(DYNAMIC if system > 1 else ()), f"system{system}"]


def state_bytes(system: int) -> int:
    """The state the application keeps for the core (core_ecu.c's statics): the system's
    state, Com's, the two ticks Com can complete at once and the step's outputs."""
    out = _run(["arm-none-eabi-nm", "-S", str(FIRMWARE / f"core_system{system}.elf")], ROOT).stdout
    sizes = {p[3]: int(p[1], 16) for p in (ln.split() for ln in out.splitlines()) if len(p) == 4}
    return sum(sizes[name] for name in ("state", "com", "ticks", "outputs"))


def sizes(system: int) -> dict:
    flash = ram = 0
    for name in objects(system):
        out = _run(["arm-none-eabi-size", "-A", str(OBJ / f"{name}.o")], ROOT).stdout
        for line in out.splitlines():
            parts = line.split()
            if len(parts) >= 2 and parts[1].isdigit():
                if parts[0].startswith((".text", ".rodata")):
                    flash += int(parts[1])
                elif parts[0].startswith((".data", ".bss")):
                    ram += int(parts[1])
    return {"flash_bytes": flash, "ram_bytes": ram, "state_bytes": state_bytes(system)}


NODE = re.compile(r'node: \{ title: "([^"]+)" label: "[^"]*?(?:\\n(\d+) bytes \((\w+)\))?" ')
EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')


def call_graph() -> tuple[dict[str, int], dict[str, set[str]], set[str]]:
    """Each function's static frame [bytes], its callees, and the dynamic frames."""
    frame, calls, dynamic = {}, {}, set()
    for ci in OBJ.glob("*.ci"):
        text = ci.read_text()
        for name, size, kind in NODE.findall(text):
            if size:
                frame[name] = int(size)
                if kind != "static":
                    dynamic.add(name)
        for a, b in EDGE.findall(text):
            calls.setdefault(a, set()).add(b)
    return frame, calls, dynamic


def deepest(root: str, frame, calls) -> tuple[int, list[str], set[str]]:
    """The largest sum of frames on a call path from root, the path, and the callees with
    no frame (library routines). The core has no recursion (a cycle is an error)."""
    external: set[str] = set()

    def walk(f: str, seen: tuple) -> tuple[int, list[str]]:
        if f in seen:
            raise SystemExit(f"bench_firmware: recursion through {f}")
        if f not in frame:
            external.add(f)
            return 0, []
        best = (0, [])
        for g in calls.get(f, ()):
            best = max(best, walk(g, seen + (f,)))
        return frame[f] + best[0], [f, *best[1]]

    total, path = walk(root, ())
    return total, path, external


def qemu_costs(system: int, frames: Path) -> dict:
    with tempfile.TemporaryFile("w+") as out:       # QEMU's semihosting output: a file
        p = subprocess.run([*QEMU, "-kernel", str(FIRMWARE / f"core_system{system}_cost.elf"),
                            "-append", frames.name], cwd=frames.parent, stdout=out,
                           stderr=subprocess.PIPE, text=True, timeout=600)
        out.seek(0)
        lines = [ln.split() for ln in out.read().splitlines() if ln.startswith("cost ")]
    if p.returncode != 0 or not lines:
        sys.exit(f"bench_firmware: QEMU on core_system{system}_cost.elf: {p.stderr.strip()}")
    com = sorted(int(x[2]) * INSTRUCTIONS_PER_COUNT for x in lines)
    step = sorted(int(x[3]) * INSTRUCTIONS_PER_COUNT for x in lines)
    q = lambda v, f: v[min(len(v) - 1, int(f * len(v)))]      # noqa: E731
    return {"ticks": len(lines), "step_p50": q(step, 0.5), "step_p99": q(step, 0.99),
            "step_max": step[-1], "com_p50": q(com, 0.5), "com_max": com[-1]}


def host_times(system: int, frames: Path, repeat: int) -> dict:
    """The step's p50 and p99 [us] on the host, each the median over ``repeat`` runs."""
    p50, p99 = [], []
    for _ in range(repeat):
        out = _run([str(FIRMWARE / f"core_system{system}_cost_host"), frames.name], frames.parent).stdout
        ns = sorted(int(ln.split()[3]) for ln in out.splitlines() if ln.startswith("cost "))
        p50.append(ns[len(ns) // 2] / 1000.0)
        p99.append(ns[min(len(ns) - 1, int(0.99 * len(ns)))] / 1000.0)
    return {"host_step_p50_us": round(statistics.median(p50), 3),
            "host_step_p99_us": round(statistics.median(p99), 3)}


def callgrind(system: int, frames: Path) -> int | None:
    """x86 instructions of every step of the run on the host float build, less the
    reporting call's, or None without valgrind."""
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "callgrind.out"
        try:
            subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                            f"--toggle-collect=system{system}_step",
                            str(FIRMWARE / f"core_system{system}_host"), frames.name],
                           cwd=frames.parent, capture_output=True, timeout=600, check=True)
        except FileNotFoundError:
            return None
        text = subprocess.run(["callgrind_annotate", "--inclusive=yes", str(out)],
                              capture_output=True, text=True, check=True).stdout
    incl = {m.group(2): int(m.group(1).replace(",", ""))
            for m in re.finditer(r"^\s*([\d,]+) \([^)]*\)\s+\S*:(\w+) ", text, re.M)}
    return incl.get(f"system{system}_step", 0) - incl.get("report", 0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=Path, help="a frame file (default: a 70 s fault run, recorded)")
    ap.add_argument("--repeat", type=int, default=5, help="host timing runs (default 5)")
    ap.add_argument("--json", type=Path, metavar="FILE", help="write the figures there too")
    args = ap.parse_args()
    _run(["make", "--no-print-directory", "-s", "firmware", "firmware-objects"], ROOT)
    with tempfile.TemporaryDirectory() as tmp:
        frames = args.frames.resolve() if args.frames else record(Path(tmp))
        frame, calls, dynamic = call_graph()
        com_stack, com_path, com_ext = deepest("com_receive_records", frame, calls)
        rows = []
        for n in (1, 2, 3):
            step_stack, step_path, ext = deepest(f"system{n}_step", frame, calls)
            cost = qemu_costs(n, frames)
            host = callgrind(n, frames)
            row = {"system": n, **sizes(n), "stack_step_bytes": step_stack,
                   "stack_com_bytes": com_stack, "stack_path": step_path,
                   "external": sorted(ext | com_ext), **{f"m4_{k}": v for k, v in cost.items()},
                   "host_x86_per_tick": None if host is None else round(host / cost["ticks"]),
                   **host_times(n, frames, args.repeat)}
            rows.append(row)
            print(f"system {n}: flash {row['flash_bytes']} B, RAM {row['ram_bytes']} B and "
                  f"{row['state_bytes']} B of state, stack "
                  f"{max(step_stack, com_stack)} B (step {step_stack}, com_receive_records {com_stack}); "
                  f"Cortex-M4 instructions a step p50 {cost['step_p50']}, p99 {cost['step_p99']}, "
                  f"max {cost['step_max']}; Com a tick p50 {cost['com_p50']}, max {cost['com_max']}; "
                  f"host x86 {row['host_x86_per_tick']} a step (target: System 3's step <= 10 000); "
                  f"host step p50 {row['host_step_p50_us']} us, p99 {row['host_step_p99_us']} us "
                  f"(target p99 <= 5 us)")
        if dynamic:
            print(f"frames not static: {', '.join(sorted(dynamic))}")
    write_figures(args.json, "firmware", {
        "rows": rows, "frames": "70 s FTP75, f_U_batt_sens_a +20 V from 30 s" if not args.frames
        else str(args.frames), "instructions_per_count": INSTRUCTIONS_PER_COUNT,
        "repeat": args.repeat,
        "target": "System 3's step <= 10 000 Cortex-M4 instructions; host step p99 <= 5 us"})


if __name__ == "__main__":
    main()
