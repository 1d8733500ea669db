"""The C core on a Cortex-M4F: ``make firmware`` builds bare-metal images for the MPS2-AN386
board with the strict flags, QEMU runs them, the self-test passes on the target, and the
trace of a recorded fault run's raw frames on the target equals the host float build's
line for line, with the Python's CRC verdicts and the Python's decoded values.

Without the cross compiler or QEMU the tests that need them are skipped, the reason
naming the package to install; ``.ci/run`` installs them and sets FIRMWARE_REQUIRED=1,
under which a missing tool fails the tests instead."""

from __future__ import annotations

import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

import can
import pytest

from ecu_diag.core import frames
from ecu_diag.replay import read_log
from truckbus.codec import Checker
from truckbus.dbc import PLANT, load_database, messages_from

pytestmark = pytest.mark.slow      # drives whole cycles (make check leaves it out)

ROOT = Path(__file__).parent.parent
FIRMWARE = ROOT / "out" / "firmware"
QEMU = ["qemu-system-arm", "-M", "mps2-an386", "-nographic",
        "-semihosting-config", "enable=on,target=native"]
TOOLS = {"arm-none-eabi-gcc": "gcc-arm-none-eabi libnewlib-arm-none-eabi",
         "qemu-system-arm": "qemu-system-arm"}
TICKS = 5601                     # 70 s of 80 Hz ticks, tick 0 included
SYSTEMS = (1, 2, 3)
IMAGES = ("core_selftest.elf", "core_trace.elf", *(f"core_system{n}.elf" for n in SYSTEMS))
FAULT_AT = 30.0                  # [s]: +20 V on U_batt sensor a
PLANT_IDS = [m.frame_id for m in messages_from(load_database(), PLANT)]   # a tick's frames


def missing_tool(path: str | None = None) -> str | None:
    """One line naming the first missing tool and its package, or None."""
    for tool, package in TOOLS.items():
        if shutil.which(tool, path=path) is None:
            return f"{tool} not found: apt-get install {package}"
    return None


def _require_tools() -> None:
    line = missing_tool()
    if line and os.environ.get("FIRMWARE_REQUIRED") == "1":
        pytest.fail(line, pytrace=False)
    if line:
        pytest.skip(line)


def _make(*args: str) -> subprocess.CompletedProcess:
    # a make of our own, not a job of a make that runs these tests
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    return subprocess.run(["make", "--no-print-directory", "-s", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)


def _run(argv: list[str], cwd: Path, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run argv and wait at most ``timeout`` seconds; the process is killed if it is still
    running when this returns or raises. Its output goes to files, not pipes: with
    -nographic, QEMU loses semihosting output when a pipe it writes to is full."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(argv, cwd=cwd, stdout=out, stderr=err,
                                stdin=subprocess.DEVNULL, text=True)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            pytest.fail(f"{argv[0]} still running after {timeout:g} s: {' '.join(argv)}",
                        pytrace=False)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        out.seek(0)
        err.seek(0)
        return subprocess.CompletedProcess(argv, proc.returncode, out.read(), err.read())


def qemu(image: str, *args: str, cwd: Path, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """An image of out/firmware under QEMU, ``args`` its semihosting command line (-append):
    files it opens are relative to ``cwd``, QEMU's working directory."""
    argv = [*QEMU, "-kernel", str(FIRMWARE / image)]
    if args:
        argv += ["-append", " ".join(args)]
    return _run(argv, cwd, timeout)


def host_trace(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return _run([str(FIRMWARE / "core_trace_host"), *args], cwd)


@pytest.fixture(scope="module")
def firmware() -> str:
    _require_tools()
    p = _make("firmware")
    assert p.returncode == 0 and p.stderr == "", p.stdout + p.stderr
    return p.stdout


# -- the build ---------------------------------------------------------------------------

def test_make_firmware_uses_the_flags_and_prints_the_images_sizes(firmware, tmp_path):
    dry = _make("-n", "firmware", f"FW_OUT={tmp_path}")
    for flag in ("-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-mthumb",
                 "-std=c99", "-Wall", "-Wextra", "-Wconversion", "-Werror", "-O2",
                 "-ffunction-sections", "-fdata-sections", "-DCORE_FLOAT32", "-nostartfiles",
                 "--specs=nano.specs", "--specs=rdimon.specs", "-Wl,--gc-sections",
                 "mps2_an386.ld"):
        assert flag in dry.stdout, (flag, dry.stdout)
    for src in sorted((ROOT / "ecu_diag/core/src").glob("*.c")) + sorted(
            (ROOT / "ecu_diag/core/generated").glob("*.c")):
        assert str(src.relative_to(ROOT)) in dry.stdout, src
    sizes = {}
    for line in firmware.splitlines():
        m = re.match(r"\s*(\d+)\s+(\d+)\s+(\d+)\s+\d+\s+[0-9a-f]+\s+(\S+)$", line)
        if m:
            sizes[Path(m.group(4)).name] = tuple(int(x) for x in m.groups()[:3])
    assert set(sizes) == {"core_selftest.elf", "core_trace.elf", *(
        f"core_system{n}.elf" for n in SYSTEMS)}, firmware
    for text, data, bss in sizes.values():
        assert 0 < text < 64 * 1024 and data < 1024 and bss < 64 * 1024, sizes


def test_the_vector_table_is_at_0_with_the_stack_at_the_top_of_ram(firmware):
    for image in IMAGES:
        nm = subprocess.run(["arm-none-eabi-nm", str(FIRMWARE / image)], capture_output=True,
                            text=True, check=True, timeout=30).stdout
        symbols = {ln.split()[2]: int(ln.split()[0], 16) for ln in nm.splitlines()
                   if len(ln.split()) == 3}
        assert symbols["vector_table"] == 0x00000000
        assert symbols["__stack_top__"] == 0x20400000
        assert 0x20000000 <= symbols["__bss_end__"] < 0x20400000


def _libm_functions() -> set[str]:
    """The functions newlib's libm of the images' flags defines (nm of its libm.a)."""
    lib = subprocess.run(["arm-none-eabi-gcc", "-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16",
                          "-mfloat-abi=hard", "-mthumb", "-print-file-name=libm.a"],
                         capture_output=True, text=True, check=True, timeout=60).stdout.strip()
    nm = subprocess.run(["arm-none-eabi-nm", "--defined-only", lib], capture_output=True,
                        text=True, check=True, timeout=60).stdout
    return {f[2] for f in (line.split() for line in nm.splitlines()) if len(f) == 3}


def test_the_images_fuse_no_multiply_and_add(firmware):
    """-std=c99 keeps GCC from contracting a * b + c into the M4F's VFMA, so each
    operation of the core is rounded as on the host. The C library's own routines are
    its own: newlib's sinf (the road on board's g sin(grade)) is built with VFMA, and it
    is no other libm's (glibc's on the host) bit for bit anyway."""
    libm = _libm_functions()
    for image in IMAGES:
        dis = subprocess.run(["arm-none-eabi-objdump", "-d", str(FIRMWARE / image)],
                             capture_output=True, text=True, check=True, timeout=60).stdout
        assert "vadd.f32" in dis or image == "core_selftest.elf"
        fused = set()
        for name, body in re.findall(r"^[0-9a-f]+ <([^>]+)>:\n(.*?)(?=^[0-9a-f]+ <|\Z)", dis,
                                     re.M | re.S):
            if re.search(r"\svf(n)?m[as]\.", body):
                fused.add(name)
        assert fused <= libm, (image, sorted(fused - libm))


def test_a_missing_cross_compiler_is_named_with_its_package(tmp_path):
    p = _make("firmware", f"FW_OUT={tmp_path}", "FW_CC=no-such-gcc")
    assert p.returncode != 0
    assert p.stdout.strip() == "no-such-gcc not found: apt-get install gcc-arm-none-eabi", p.stdout


def test_a_missing_tool_is_one_line_naming_its_package(tmp_path):
    assert missing_tool(path=str(tmp_path)) == (
        "arm-none-eabi-gcc not found: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi")
    (tmp_path / "arm-none-eabi-gcc").write_text("#!/bin/sh\n")
    (tmp_path / "arm-none-eabi-gcc").chmod(0o755)
    assert missing_tool(path=str(tmp_path)) == "qemu-system-arm not found: apt-get install qemu-system-arm"


# -- the self-test -----------------------------------------------------------------------

def test_the_self_test_passes_on_the_target(firmware, tmp_path):
    p = qemu("core_selftest.elf", cwd=tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr
    assert re.fullmatch(r"test_core \(float\): \d+ checks, 0 failed", p.stdout.strip()), p.stdout


# -- the frame file ----------------------------------------------------------------------

def test_frames_py_writes_the_format_of_frame_file_h(tmp_path):
    header = (ROOT / "ecu_diag/core/tests/frame_file.h").read_text()
    define = dict(re.findall(r"#define (FRAME_\w+) (.+)", header))
    assert define["FRAME_FILE_MAGIC"] == '"CANFRM1\\n"' and frames.MAGIC == b"CANFRM1\n"
    assert int(define["FRAME_FILE_MAGIC_SIZE"]) == len(frames.MAGIC)
    com_h = (ROOT / "ecu_diag/core/include/com.h").read_text()
    record = dict(re.findall(r"#define (COM_RECORD_\w+) (.+)", com_h))
    assert define["FRAME_RECORD_SIZE"] == "COM_RECORD_SIZE"
    assert int(record["COM_RECORD_SIZE"]) == frames.RECORD.size
    assert int(record["COM_RECORD_DATA"]) == 8 and frames.RECORD.format.endswith("8s")
    assert int(record["COM_RECORD_EXTENDED"].rstrip("u"), 16) == frames.FLAG_EXTENDED
    assert int(record["COM_RECORD_REMOTE"].rstrip("u"), 16) == frames.FLAG_REMOTE
    assert int(record["COM_RECORD_ERROR"].rstrip("u"), 16) == frames.FLAG_ERROR
    assert int(define["FRAME_FILE_MAX_RECORDS"].rstrip("L")) == frames.MAX_RECORDS
    sent = [can.Message(arbitration_id=0x0CFF1003, is_extended_id=True, data=bytes(range(8))),
            can.Message(arbitration_id=0x123, is_extended_id=False, data=b"\x01\x02\x03"),
            can.Message(arbitration_id=0x0CFF1503, is_extended_id=True, is_remote_frame=True, dlc=8)]
    path = tmp_path / "f.bin"
    assert frames.write_frames(path, sent) == 3
    raw = path.read_bytes()
    assert raw[:8] == b"CANFRM1\n" and len(raw) == 8 + 3 * 16
    assert raw[8:24] == b"\x03\x10\xff\x0c\x08\x01\x00\x00" + bytes(range(8))
    back = frames.read_frames(path)
    assert [(f.arbitration_id, f.is_extended_id, f.is_remote_frame, f.dlc, bytes(f.data))
            for f in back] == [(f.arbitration_id, f.is_extended_id, f.is_remote_frame, f.dlc,
                                bytes(f.data)) for f in sent]
    with pytest.raises(frames.FrameFileError, match="at most 8"):
        frames.write_frames(tmp_path / "fd.bin", [can.Message(arbitration_id=1, is_fd=True,
                                                              data=bytes(12))])
    assert not (tmp_path / "fd.bin").exists()


# -- the trace of a recorded fault run ---------------------------------------------------

@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> tuple[Path, list[can.Message]]:
    """70 s of FTP75 with +20 V on U_batt sensor a from 30 s: the plant's frames as
    ``plant-sim run --log`` writes them, and as a frame file."""
    d = tmp_path_factory.mktemp("fault_run")
    (d / "fault.toml").write_text(
        'name = "u_batt_a_at_30s"\ncycle = "ftp75"\nduration_s = 70.0\nseed = 1\n\n'
        f'[[faults]]\nname = "f_U_batt_sens_a"\nstart_s = {FAULT_AT}\nmagnitude = 20.0\n')
    p = _run([sys.executable, "-m", "plant_sim", "run", str(d / "fault.toml"), "--log",
              str(d / "run.log"), "--quiet"], cwd=ROOT, timeout=120)
    assert p.returncode == 0, p.stderr
    log = list(read_log(d / "run.log"))
    assert frames.write_frames(d / "frames.bin", log) == len(log)
    return d, log


@pytest.fixture(scope="module")
def traces(firmware, recording) -> tuple[subprocess.CompletedProcess, subprocess.CompletedProcess]:
    d, _ = recording
    return host_trace("frames.bin", cwd=d), qemu("core_trace.elf", "frames.bin", cwd=d)


def test_the_targets_trace_of_a_fault_run_equals_the_host_float_builds(recording, traces):
    _, log = recording
    host, target = traces
    assert host.returncode == 0 and host.stderr == "", host.stderr
    assert target.returncode == 0 and target.stderr == "", target.stderr
    h, t = host.stdout.splitlines(), target.stdout.splitlines()
    n = len(messages_from(load_database(), PLANT))
    assert len(log) == n * TICKS and len(h) == len(log) and len(t) == len(log)
    for i, (a, b) in enumerate(zip(h, t)):
        assert a == b, f"line {i}: host {a!r}, target {b!r}"
    # the run's plant frames of each tick, every one accepted, a DRIVER line per tick
    assert [ln.split()[1] for ln in h[:n]] == [m.name for m in messages_from(load_database(), PLANT)]
    assert sum(" : " in ln for ln in h) == TICKS


def _f32(x: float) -> float:
    return struct.unpack("f", struct.pack("f", x))[0]


def test_the_trace_holds_the_pythons_decoded_values_in_float(recording, traces):
    _, log = recording
    db = load_database()
    lines = traces[0].stdout.splitlines()
    du = []
    for i in range(0, len(log)):
        msg, fields = db.get_message_by_frame_id(log[i].arbitration_id), lines[i].split()
        values = msg.decode(bytes(log[i].data), decode_choices=False, scaling=True)
        names = [s.name for s in msg.signals if s.name not in ("crc", "alive_counter")]
        n = len(names)
        assert fields[:3] == [str(i), msg.name, str(int(values["alive_counter"]))], lines[i]
        got = [float.fromhex(x) for x in fields[3:3 + n]]
        assert got == [_f32(values[k]) for k in names], (lines[i], values)
        if msg.name == "PLANT_BATTERY":
            du.append((i // len(PLANT_IDS) / 80.0, got[0] - got[1]))
    # the fault is in the recording: sensor a reads 20 V above sensor b from 30 s on
    assert max(abs(x) for t, x in du if t < FAULT_AT - 0.1) < 5.0
    assert min(x for t, x in du if t > FAULT_AT + 0.1) > 15.0


def _corrupted(log: list[can.Message]) -> list[can.Message]:
    """The run's first 60 frames with refused ones among them: a flipped data byte, a
    flipped CRC byte, a DLC one byte short, an ECU frame, a standard identifier, a remote frame."""
    out = [can.Message(arbitration_id=f.arbitration_id, is_extended_id=True, data=bytes(f.data))
           for f in log[:60]]
    flip = bytearray(out[7].data)
    flip[5] ^= 0x10
    out[7].data = flip
    crc = bytearray(out[40].data)
    crc[0] ^= 0x01
    out[40].data = crc
    out[13] = can.Message(arbitration_id=out[13].arbitration_id, is_extended_id=True,
                          data=bytes(out[13].data)[:-1])
    out[20] = can.Message(arbitration_id=0x18FF24F9, is_extended_id=True, data=bytes(8))
    out[26] = can.Message(arbitration_id=0x123, is_extended_id=False, data=bytes(8))
    out[31] = can.Message(arbitration_id=out[31].arbitration_id, is_extended_id=True,
                          is_remote_frame=True, dlc=8)
    return out


def test_refused_frames_get_the_pythons_verdict_on_host_and_target(firmware, recording, tmp_path):
    _, log = recording
    bad = _corrupted(log)
    frames.write_frames(tmp_path / "bad.bin", bad)
    host, target = host_trace("bad.bin", cwd=tmp_path), qemu("core_trace.elf", "bad.bin", cwd=tmp_path)
    assert host.returncode == 0 and target.returncode == 0, host.stderr + target.stderr
    assert host.stdout == target.stdout
    checker = Checker(messages_from(load_database(), PLANT))
    verdicts = []
    for f in bad:
        refusal = checker.check(f).refusal
        verdicts.append(refusal if refusal in ("unknown_id", "bad_dlc", "bad_crc") else "decoded")
    traced = []
    for ln in host.stdout.splitlines():
        words = ln.split()
        traced.append(words[1] if words[1] == "unknown_id" else
                      words[2] if words[2] in ("bad_dlc", "bad_crc") else "decoded")
    assert traced == verdicts
    assert [i for i, v in enumerate(verdicts) if v != "decoded"] == [7, 13, 20, 26, 31, 40]
    assert host.stdout.splitlines()[26] == "26 unknown_id 00000123"


def test_a_file_not_of_the_format_is_refused_on_host_and_target(firmware, tmp_path):
    (tmp_path / "run.log").write_text("(0.000000) can0 0CFF1003#110000008F098709 R\n")
    for p in (host_trace("run.log", cwd=tmp_path), qemu("core_trace.elf", "run.log", cwd=tmp_path)):
        assert p.returncode == 1 and p.stdout == "", p
        assert p.stderr.strip() == ("core_trace: run.log: not a frame file (its first bytes "
                                    "are not FRAME_FILE_MAGIC)"), p.stderr
    for p in (host_trace("missing.bin", cwd=tmp_path),
              qemu("core_trace.elf", "missing.bin", cwd=tmp_path)):
        assert p.returncode == 1 and p.stderr.strip() == "core_trace: missing.bin: cannot open"
    frames.write_frames(tmp_path / "cut.bin", [can.Message(arbitration_id=0x123, is_extended_id=False)])
    (tmp_path / "cut.bin").write_bytes((tmp_path / "cut.bin").read_bytes() + bytes(5))
    for p in (host_trace("cut.bin", cwd=tmp_path), qemu("core_trace.elf", "cut.bin", cwd=tmp_path)):
        assert p.returncode == 1 and p.stdout == "0 unknown_id 00000123\n", p
        assert p.stderr.strip() == "core_trace: cut.bin: ends inside a record", p.stderr
    for p in (host_trace(cwd=tmp_path), qemu("core_trace.elf", cwd=tmp_path)):
        assert p.returncode == 2 and p.stderr.startswith("usage: core_trace FRAMES"), p


def test_an_absolute_path_reaches_the_host_too(firmware, recording, tmp_path):
    d, log = recording
    p = qemu("core_trace.elf", str(d / "frames.bin"), cwd=tmp_path)
    assert p.returncode == 0 and len(p.stdout.splitlines()) == len(log)


# -- the ECU's core: Com and a diagnosis system ------------------------------------------

@pytest.fixture(scope="module")
def ecu_runs(firmware, recording) -> dict[int, tuple]:
    """core_system<N> on the recording's frames, on the host (float) and on the target."""
    d, _ = recording
    return {n: (_run([str(FIRMWARE / f"core_system{n}_host"), "frames.bin"], d),
                qemu(f"core_system{n}.elf", "frames.bin", cwd=d, timeout=180)) for n in SYSTEMS}


def _tick_lines(p: subprocess.CompletedProcess) -> list[list[str]]:
    assert p.returncode == 0 and p.stderr == "", p.stderr
    *lines, health = p.stdout.splitlines()
    assert health == f"health 0 0 0 0 0 0 0 {TICKS}"     # every frame accepted, no timeout
    return [ln.split() for ln in lines]


@pytest.mark.parametrize("system", SYSTEMS)
def test_the_targets_ecu_core_equals_the_host_float_builds_tick_for_tick(ecu_runs, system):
    host, target = ecu_runs[system]
    h, t = _tick_lines(host), _tick_lines(target)
    assert len(h) == TICKS and [int(x[0]) for x in h] == list(range(TICKS))
    for i, (a, b) in enumerate(zip(h, t)):
        assert a == b, f"tick {i}: host {a!r}, target {b!r}"


@pytest.mark.parametrize("system", SYSTEMS)
def test_the_ecu_core_on_the_target_takes_the_pythons_decisions(recording, ecu_runs, system):
    """Each tick's candidates, alarms and valid flags on the target are the Python
    reference's (Com and the system in double, on the same frames)."""
    from ecu_diag.calibration import load_calibration
    from ecu_diag.com import Com
    from ecu_diag.systems import create
    _, log = recording
    cal, db = load_calibration(), load_database()
    com = Com(db, cal["com"]["timeout_ticks"])
    py = create(system, cal, com.signal_bit, cal["com"]["tick_period"])
    state = py.init_state()
    ticks = [t for msg in log for t in com.receive(msg)] + com.flush()
    target = _tick_lines(ecu_runs[system][1])
    assert len(ticks) == len(target)
    for t, line in zip(ticks, target):
        o = py.step(state, t.values, t.usable)
        flags = line[line.index(":") + 1:]
        assert (int(line[1], 16), int(line[2], 16), int(line[3])) == (o.candidates, o.alarmed,
                                                                       o.gear), t.tick
        assert [flags[6 * k] == "1" for k in range(py.n_tests)] == [x.valid for x in o.tests]
    if system == 3:                  # what the run is for: System 3 isolates the sensor's fault
        assert o.candidates == 1 << py.faults.index("f_U_batt_sens_a")

