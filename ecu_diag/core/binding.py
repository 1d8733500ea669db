"""The C core's host libraries through ctypes, with the Python API it mirrors.

``Core("double")`` or ``Core("float")`` loads ``out/core/libcore_<numeric>.so`` (built by
``make core``), declares every function's argument and result types, and reads
``CORE_CALIBRATION`` as a ctypes structure of the generated layout. Its methods take and
return what the Python functions of the same name do (``crc8_sae_j1850(bytes)``,
``candidates(alarmed, masks, all_faults)``, ``equations``, ecu_diag.equations' functions,
and ``Validity`` objects; ``com(timeout_ticks)`` an ``ecu_diag.com.Com`` over src/com.c;
``system1()``, ``system2()`` and ``system3()`` diagnosis systems with their Python
systems' ``init_state`` and ``step`` over src/system1.c, src/system2.c, src/system3.c and
src/diagnosis.c), so a test holds the two side by side.
"""

from __future__ import annotations

import ctypes
from collections.abc import Mapping
from pathlib import Path

from ecu_diag.calibration import load_calibration
from ecu_diag.com import Tick
from ecu_diag.core.calibration_c import build
from ecu_diag.core.cstruct import Struct, ctypes_type
from ecu_diag.core.frames import received
from ecu_diag.core.generate import com_layout
from ecu_diag.diagnoser import Outputs
from truckbus.codec import REFUSALS
from truckbus.dbc import ECU, load_database, messages_from

LIBRARIES = Path(__file__).resolve().parents[2] / "out" / "core"
REALS = {"double": ctypes.c_double, "float": ctypes.c_float}


class CoreNotBuilt(OSError):
    """The host library is missing; the message says how to build it."""


class ValidityOut(ctypes.Structure):
    """dyn_validity_t of include/dynamic.h."""
    _fields_ = [("engaged", ctypes.c_int32), ("valid", ctypes.c_bool), ("start", ctypes.c_bool),
                ("update", ctypes.c_bool)]


class Core:
    """One host library of the core. Its CORE_CALIBRATION is read with the layout of the
    shipped calibration, the one the committed generated files hold (generate --check), or
    of ``calibration`` (a load_calibration result), the one the library was generated from
    where that changes the layout (an array's generated size)."""

    def __init__(self, numeric: str = "double", directory: Path = LIBRARIES,
                 calibration: dict | None = None):
        if numeric not in REALS:
            raise ValueError(f"numeric: expected one of {', '.join(REALS)}, got {numeric!r}")
        path = Path(directory) / f"libcore_{numeric}.so"
        if not path.is_file():
            raise CoreNotBuilt(f"{path}: the C core is not built; run make core")
        self.numeric, self.path = numeric, path
        self.lib = lib = ctypes.CDLL(str(path))
        real = self.real = REALS[numeric]
        u8, u32, i32, size = ctypes.c_uint8, ctypes.c_uint32, ctypes.c_int32, ctypes.c_size_t
        db = load_database()
        layout, _ = build(load_calibration() if calibration is None else calibration, db)
        self.types: dict[str, type] = {}      # every generated struct type by its C name
        try:
            self.calibration = ctypes_type(layout, real, self.types).in_dll(lib, "CORE_CALIBRATION")
        except ValueError:
            raise CoreNotBuilt(f"{path}: has no CORE_CALIBRATION; run make core") from None
        dl, rf, val = (ctypes.POINTER(self.types[n]) for n in
                       ("core_driveline_t", "core_residual_filter_t", "core_validity_t"))
        messages, values = com_layout(db)
        self.com_tick_t, self.com_t = _com_types(real, len(messages), len(values),
                                                 max(len(m.signals) for m in messages))
        tick_p, com_p, text = (ctypes.POINTER(self.com_tick_t), ctypes.POINTER(self.com_t),
                               ctypes.c_char_p)
        (self.diag_state_t, self.diag_filter_t, self.diag_residuals_t, self.diag_outputs_t,
         self.road_state_t, self.system1_state_t, self.system2_state_t,
         self.system3_state_t) = _diag_types(
            real, {m: _dim(layout, m) for m in (
                "CORE_MAX_TESTS", "CORE_MAX_RESIDUALS", "CORE_MAX_EXONERATIONS")})
        self.diag_report_t = ctypes.CFUNCTYPE(None, ctypes.c_void_p,
                                              ctypes.POINTER(self.diag_outputs_t))
        cal_p, system_p = (ctypes.POINTER(self.types[n]) for n in ("core_calibration_t", "core_system_t"))
        data8 = ctypes.POINTER(u8)
        dstate_p, filter_p, res_p, out_p, s1_p, s2_p, s3_p = (ctypes.POINTER(t) for t in (
            self.diag_state_t, self.diag_filter_t, self.diag_residuals_t, self.diag_outputs_t,
            self.system1_state_t, self.system2_state_t, self.system3_state_t))
        reals = ctypes.POINTER(real)
        signatures = {
            "e2e_crc8_sae_j1850": (u8, [ctypes.POINTER(u8), size]),
            "e2e_frame_crc": (u8, [ctypes.POINTER(u8), size, size]),
            "e2e_next_counter": (u8, [u8]),
            "isolation_candidates": (u32, [u32, ctypes.POINTER(u32), i32, u32]),
            "truck_model_interp": (real, [real, ctypes.POINTER(real), ctypes.POINTER(real), i32]),
            "truck_model_battery_current_bound": (real, [real] * 11),
            "truck_model_em_torque_bound": (real, [real] * 8),
            "truck_model_power_balance_bound": (real, [real] * 6),
            "truck_model_road_bound": (real, [dl] + [real] * 4),
            **{f"eq_{name}": (real, [real] * n) for name, n in REAL_EQUATIONS.items()},
            "eq_root_discriminant": (real, [real, real, i32]),
            "eq_em_current_root": (real, [real, real, i32]),
            "eq_engine_torque": (real, [dl, real, real]),
            "eq_fuel_rate": (real, [dl, real, real]),
            "eq_wheel_torque_a": (real, [dl, real, real]),
            "eq_wheel_torque_b": (real, [dl] + [real] * 7),
            "eq_road_torque": (real, [dl, real, real]),
            "eq_road_inertia": (real, [dl, real, real, real]),
            "road_solve2": (ctypes.c_bool, [reals, reals, reals]),
            "eq_residual_filter_init": (None, [rf, ctypes.POINTER(real)] + [real] * 3),
            "eq_residual_filter_step": (real, [rf, ctypes.POINTER(real)] + [real] * 3),
            "dyn_validity_step": (ValidityOut, [val, i32, ctypes.c_bool]),
            "com_init": (None, [com_p, i32]),
            "com_receive_records": (i32, [com_p, ctypes.c_char_p, i32, tick_p]),
            "com_flush": (i32, [com_p, tick_p]),
            "com_tx_test_status": (ctypes.c_bool, [i32, out_p, u8, data8]),
            "com_tx_candidates": (ctypes.c_bool, [out_p, i32, ctypes.c_int64, u8, data8]),
            "com_tx_health": (ctypes.c_bool, [i32, com_p, u8, data8]),
            "com_tx_message_name": (text, [i32]),
            "com_value_name": (text, [i32]),
            "com_message_name": (text, [i32]),
            "com_refusal_name": (text, [i32]),
            "diag_usable": (u32, [u32]),
            "diag_init": (None, [dstate_p]),
            "diag_voltage_filter": (real, [filter_p, real, real]),
            "diag_sampled_gear": (i32, [dstate_p, real, i32]),
            "diag_step": (None, [system_p, dstate_p, res_p, u32, out_p]),
            "system1_init": (None, [s1_p]),
            "system1_residuals": (None, [cal_p, s1_p, reals, res_p]),
            "system1_step": (None, [cal_p, s1_p, reals, u32, out_p, self.diag_report_t,
                                    ctypes.c_void_p]),
            "system2_init": (None, [s2_p]),
            "system2_residuals": (None, [cal_p, s2_p, reals, u32, res_p]),
            "system2_step": (None, [cal_p, s2_p, reals, u32, out_p, self.diag_report_t,
                                    ctypes.c_void_p]),
            "system3_init": (None, [s3_p]),
            "system3_residuals": (None, [cal_p, s3_p, reals, u32, res_p]),
            "system3_step": (None, [cal_p, s3_p, reals, u32, out_p, self.diag_report_t,
                                    ctypes.c_void_p]),
        }
        for name, (restype, argtypes) in signatures.items():
            try:
                f = getattr(lib, name)
            except AttributeError:
                raise CoreNotBuilt(f"{path}: has no {name}, built from older sources; "
                                   "run make core") from None
            f.restype, f.argtypes = restype, argtypes
        # the Python module-level functions of ecu_diag.truck_model, one for one
        self.battery_current_bound = lib.truck_model_battery_current_bound
        self.em_torque_bound = lib.truck_model_em_torque_bound
        self.power_balance_bound = lib.truck_model_power_balance_bound
        self.equations = Equations(self)
        self.next_counter = lib.e2e_next_counter
        # the library's orders of messages, values and refusals, which its ticks and
        # counters follow: the DBC's, as the generator wrote them (com_plant.h)
        self.com_messages = _names(lib.com_message_name)
        self.com_values = _names(lib.com_value_name)
        self.com_refusals = _names(lib.com_refusal_name)
        self.com_index = {name: k for k, name in enumerate(self.com_values)}
        self.tx_messages = _names(lib.com_tx_message_name)     # the ECU's, COM_TX_... order
        if self.tx_messages != [m.name for m in messages_from(db, ECU)]:
            raise CoreNotBuilt(f"{path}: built from other generated files; run make core")
        if (self.com_messages != [m.name for m in messages] or self.com_values != values
                or self.com_refusals != list(REFUSALS)):
            raise CoreNotBuilt(f"{path}: built from other generated files; run make core")

    # -- truckbus.e2e --------------------------------------------------------------------
    def crc8_sae_j1850(self, data: bytes) -> int:
        buf = (ctypes.c_uint8 * max(len(data), 1)).from_buffer_copy(data.ljust(1, b"\0"))
        return self.lib.e2e_crc8_sae_j1850(buf, len(data))

    def frame_crc(self, data: bytes, crc_index: int) -> int:
        buf = (ctypes.c_uint8 * max(len(data), 1)).from_buffer_copy(data.ljust(1, b"\0"))
        return self.lib.e2e_frame_crc(buf, len(data), crc_index)

    # -- ecu_diag.isolation and truck_model ----------------------------------------------
    def candidates(self, alarmed: int, masks: list[int], all_faults: int) -> int:
        arr = (ctypes.c_uint32 * max(len(masks), 1))(*masks)
        return self.lib.isolation_candidates(alarmed, arr, len(masks), all_faults)

    def interp(self, x: float, xs: list[float], ys: list[float]) -> float:
        n = len(xs)
        return self.lib.truck_model_interp(x, (self.real * n)(*xs), (self.real * n)(*ys), n)

    def solve2(self, S: list[float], Sr: list[float]) -> tuple[float, float] | None:
        """systems.road.solve2 over src/road.c: the solution, or None when singular."""
        theta = (self.real * 2)()
        if not self.lib.road_solve2((self.real * 3)(*S), (self.real * 2)(*Sr), theta):
            return None
        return theta[0], theta[1]

    def road_bound(self, dl, m: float, d_m: float, d_Cr: float, grade: float) -> float:
        """truck_model.road_bound over a core_driveline_t (driveline())."""
        return self.lib.truck_model_road_bound(ctypes.byref(dl), m, d_m, d_Cr, grade)

    # -- ecu_diag.driveline's records ------------------------------------------------------
    def driveline(self):
        """The calibration's Driveline record, CORE_CALIBRATION.derived.driveline."""
        return self.calibration.derived.driveline

    def residual_filter(self, alpha: float, e: float, g: float):
        """A ResidualFilter record, a core_residual_filter_t."""
        return self.types["core_residual_filter_t"](alpha, e, g)

    def validity(self, delay: int, holdoff: int) -> Validity:
        return Validity(self, self.types["core_validity_t"](delay, holdoff))

    # -- ecu_diag.com ---------------------------------------------------------------------
    def com(self, timeout_ticks: int) -> CCom:
        """ecu_diag.com.Com(db, timeout_ticks) over a com_t of its own."""
        return CCom(self, timeout_ticks)

    # -- ecu_diag.systems ------------------------------------------------------------------
    def system1(self, report=None) -> CSystem1:
        """ecu_diag.systems.system1.System1 over src/system1.c, with the library's
        calibration; ``report(outputs)``, when given, is called from the C's reporting
        call on every step."""
        return CSystem1(self, report)

    def system2(self, report=None) -> CSystem2:
        """ecu_diag.systems.system2.System2 over src/system2.c, as system1()."""
        return CSystem2(self, report)

    def system3(self, report=None) -> CSystem3:
        """ecu_diag.systems.system3.System3 over src/system3.c, as system1()."""
        return CSystem3(self, report)


# the functions of src/equations.c of real_t arguments only: their number
REAL_EQUATIONS = {"em_current": 4, "em_torque": 5, "em_voltage": 4, "em_speed": 4,
                   "battery_current_of_em": 5, "em_current_of_battery": 3, "battery_voltage": 3,
                   "battery_current_of_voltage": 3, "battery_current": 5, "lowpass": 3,
                   "cusum_step": 3}


class Equations:
    """ecu_diag.equations over src/equations.c: the same functions of the same arguments;
    ``dl`` and ``rf`` are the library's records (Core.driveline(), Core.residual_filter())."""

    def __init__(self, core: Core):
        lib, self._real = core.lib, core.real
        for name in REAL_EQUATIONS:
            setattr(self, name, getattr(lib, f"eq_{name}"))
        self.root_discriminant, self.em_current_root = lib.eq_root_discriminant, lib.eq_em_current_root
        self._lib = lib

    def engine_torque(self, dl, ice_controller: float, w_ice: float) -> float:
        return self._lib.eq_engine_torque(ctypes.byref(dl), ice_controller, w_ice)

    def fuel_rate(self, dl, ice_controller: float, w_ice: float) -> float:
        return self._lib.eq_fuel_rate(ctypes.byref(dl), ice_controller, w_ice)

    def wheel_torque_a(self, dl, u_gb: float, m: float) -> float:
        return self._lib.eq_wheel_torque_a(ctypes.byref(dl), u_gb, m)

    def wheel_torque_b(self, dl, u_gb: float, m: float, w_gb: float, w_ice: float, T_ice: float,
                       T_em: float, T_brake_control: float) -> float:
        return self._lib.eq_wheel_torque_b(ctypes.byref(dl), u_gb, m, w_gb, w_ice, T_ice, T_em,
                                           T_brake_control)

    def road_torque(self, dl, m: float, s: float) -> float:
        return self._lib.eq_road_torque(ctypes.byref(dl), m, s)

    def road_inertia(self, dl, u_gb: float, m: float, k_pitch: float) -> float:
        return self._lib.eq_road_inertia(ctypes.byref(dl), u_gb, m, k_pitch)

    def residual_filter_init(self, rf, a: float, w_init: float, b: float) -> tuple[float, float]:
        x = (self._real * 2)()
        self._lib.eq_residual_filter_init(ctypes.byref(rf), x, a, w_init, b)
        return x[0], x[1]

    def residual_filter_step(self, rf, x: float, b_f: float, a: float, b: float, w: float
                             ) -> tuple[float, float, float]:
        st = (self._real * 2)(x, b_f)
        r = self._lib.eq_residual_filter_step(ctypes.byref(rf), st, a, b, w)
        return r, st[0], st[1]


class Validity:
    """ecu_diag.driveline.Validity over a core_validity_t."""

    def __init__(self, core: Core, constants):
        self.lib, self.v = core.lib, ctypes.byref(constants)
        self.constants = constants

    def step(self, ticks_engaged: int, engaged: bool) -> tuple[int, bool, bool, bool]:
        out = self.lib.dyn_validity_step(self.v, ticks_engaged, engaged)
        return out.engaged, out.valid, out.start, out.update


def _names(name_of) -> list[str]:
    """The names a com_*_name function gives, from 0 to its first NULL."""
    out = []
    while (name := name_of(len(out))) is not None:
        out.append(name.decode())
    return out


def _com_types(real, n_messages: int, n_values: int, n_signals: int) -> tuple[type, type]:
    """com_tick_t and com_t of include/com.h, of the generated sizes."""
    i64, u32, u8, b = ctypes.c_int64, ctypes.c_uint32, ctypes.c_uint8, ctypes.c_bool

    class ComTick(ctypes.Structure):
        _fields_ = [("tick", i64), ("values", real * n_values), ("fresh", u32),
                    ("timed_out", u32), ("has_outage_from", b), ("outage_from", i64)]

    class ComState(ctypes.Structure):
        _fields_ = [("timeout_ticks", ctypes.c_int32), ("refused", u32 * len(REFUSALS)),
                    ("timeouts", u32), ("outages", u32), ("ticks", u32),
                    ("values", real * n_values),
                    ("has_counter_of", b * n_messages), ("counter_of", u8 * n_messages),
                    ("has_last_seen", b * n_messages), ("last_seen", i64 * n_messages),
                    ("timed_out", u32),
                    ("assembling", b), ("counter", u8), ("frames", u32),
                    ("pending", real * n_values), ("has_raw_tick", b), ("raw_tick", i64),
                    ("has_last_tick", b), ("last_tick", i64), ("last_counter", u8)]

    return ComTick, ComState


BURST = 32      # frames handed to the C Com in one call


def _packed(ok: bool, data, message: str) -> bytes:
    """The bytes src/com_tx.c packed, or why it packed none."""
    if not ok:
        raise ValueError(f"{message}: a value that is not a number cannot be packed")
    return bytes(data)


class CValues(Mapping):
    """A C tick's values by name, as a read-only mapping over a copy of its real_t array
    (equal to the Python Com's dict); a C system of the same library steps on the array
    itself."""

    __slots__ = ("array", "index")

    def __init__(self, array, index: dict[str, int]):
        self.array, self.index = array, index

    def __getitem__(self, name: str) -> float:
        return self.array[self.index[name]]

    def __iter__(self):
        return iter(self.index)

    def __len__(self) -> int:
        return len(self.index)


class CCom:
    """ecu_diag.com.Com's receive and flush over src/com.c: the same Tick objects (values
    as floats of the library's real_t, equal to the Python's ints and floats in double),
    and its counters ``refused``, ``timeouts``, ``outages`` and ``ticks``."""

    def __init__(self, core: Core, timeout_ticks: int, state=None):
        """``state``: a com_t that has already run (a run_ecu_t's, ecu_diag.core.run),
        whose counters this Com then shows; by default a Com of its own that has seen
        nothing."""
        self.lib = core.lib
        self.names = core.com_messages
        self.all_messages = (1 << len(self.names)) - 1
        self._index = core.com_index
        self._array = core.real * len(self._index)
        self._sets: dict[int, frozenset[str]] = {}     # message names of each bitmask
        self.state = core.com_t() if state is None else state
        self._ref = ctypes.byref(self.state)
        self._out = (core.com_tick_t * (2 * BURST))()
        if state is None:
            self.lib.com_init(self._ref, timeout_ticks)
        self.timeout_ticks = timeout_ticks
        self._tx = core.tx_messages
        self._data = (ctypes.c_uint8 * 8)()

    def _names_of(self, mask: int) -> frozenset[str]:
        if mask not in self._sets:
            self._sets[mask] = frozenset(m for k, m in enumerate(self.names) if mask >> k & 1)
        return self._sets[mask]

    def _ticks(self, n: int) -> list[Tick]:
        out = []
        for t in self._out[:n]:
            out.append(Tick(t.tick, CValues(self._array.from_buffer_copy(t.values), self._index),
                            self._names_of(t.fresh), self._names_of(t.timed_out),
                            self.all_messages & ~t.timed_out,
                            t.outage_from if t.has_outage_from else None))
        return out

    def receive(self, frame) -> list[Tick]:
        """Take one frame (a python-can Message); return the ticks it completes."""
        return self.receive_frames([frame])

    def receive_frames(self, frames: list) -> list[Tick]:
        """Take frames in the order they came, BURST at a time in one call of the C;
        return the ticks they complete."""
        ticks = []
        for i in range(0, len(frames), BURST):
            burst = frames[i:i + BURST]
            n = self.lib.com_receive_records(self._ref, b"".join(map(received, burst)),
                                             len(burst), self._out)
            if n:
                ticks += self._ticks(n)
        return ticks

    def packers(self) -> dict:
        """The health frames, packed by src/com_tx.c from this Com's counters, for
        ecu.Ecu's ``packed``: by message name, f(counter, tick) -> the frame's bytes."""
        out = {}
        for name in ("ECU_HEALTH_1", "ECU_HEALTH_2"):
            k = self._tx.index(name)
            out[name] = lambda counter, tick, k=k, name=name: _packed(
                self.lib.com_tx_health(k, self._ref, counter, self._data), self._data, name)
        return out

    def flush(self) -> list[Tick]:
        """Hand on a tick still being assembled (at the end of a run)."""
        return self._ticks(self.lib.com_flush(self._ref, self._out))

    @property
    def refused(self) -> dict[str, int]:
        return dict(zip(REFUSALS, self.state.refused))

    @property
    def timeouts(self) -> int:
        return self.state.timeouts

    @property
    def outages(self) -> int:
        return self.state.outages

    @property
    def ticks(self) -> int:
        return self.state.ticks


def _dim(layout: Struct, macro: str) -> int:
    """The size of the generated array dimension ``macro`` in ``layout``."""
    for f in layout.fields:
        if f.dim is not None and f.dim.macro == macro:
            return f.dim.size
        if isinstance(f.type, Struct) and (n := _dim(f.type, macro)):
            return n
    return 0


def _diag_types(real, n: dict[str, int]) -> tuple[type, ...]:
    """diag_state_t, diag_filter_t, diag_residuals_t, diag_outputs_t (include/diagnosis.h),
    road_state_t (include/road.h), system1_state_t, system2_state_t and system3_state_t
    (include/system1.h, system2.h, system3.h), of the generated sizes."""
    b, i32, u32 = ctypes.c_bool, ctypes.c_int32, ctypes.c_uint32
    tests, residuals, ex = n["CORE_MAX_TESTS"], n["CORE_MAX_RESIDUALS"], n["CORE_MAX_EXONERATIONS"]

    class DiagState(ctypes.Structure):
        _fields_ = [("T", real * tests), ("r", real * tests), ("bound", real * tests),
                    ("valid", b * tests), ("failed", u32), ("shadow", real * ex),
                    ("exonerated", u32), ("has_gear_cmd", b), ("gear_cmd", i32), ("gear", i32)]

    class DiagFilter(ctypes.Structure):
        _fields_ = [("initialised", b), ("y", real)]

    class DiagResiduals(ctypes.Structure):
        _fields_ = [("r", real * residuals), ("valid", b * residuals),
                    ("bound", real * residuals), ("effect", real * ex)]

    class DiagTestResult(ctypes.Structure):
        _fields_ = [("valid", b), ("alarm", b), ("r", real), ("T", real), ("T_over_J", real),
                    ("bound", real)]

    class DiagOutputs(ctypes.Structure):
        _fields_ = [("n_tests", i32), ("tests", DiagTestResult * tests), ("candidates", u32),
                    ("alarmed", u32), ("gear", i32)]

    class System1State(ctypes.Structure):
        _fields_ = [("diag", DiagState), ("Uf_c", DiagFilter), ("Uf_s", DiagFilter)]

    class Speed(ctypes.Structure):
        _fields_ = [("started", b), ("w_in", real), ("w_lp", real)]

    class RoadState(ctypes.Structure):
        _fields_ = [("xr", real * 2), ("f", (real * 2) * 2), ("S", real * 3), ("Sr", real * 2),
                    ("m_sum", real), ("ax_sum", real), ("e_sum", real), ("xg", real * 2),
                    ("g_sum", real), ("grade_prev", real), ("grade_step", real),
                    ("grade_err", real), ("b_a", real), ("kappa", real), ("g_level", real),
                    ("m_level", real), ("a_level", real), ("e_level", real),
                    ("valid_ticks", i32), ("n", i32), ("since_start", i32), ("g_n", i32),
                    ("grade_age", i32), ("consistency_started", b), ("learned", b)]

    class System2State(ctypes.Structure):
        _fields_ = [("diag", DiagState), ("Uf_c", DiagFilter), ("Uf_s", DiagFilter),
                    ("x3", real * 2), ("x4", real * 2), ("engaged", i32), ("w", Speed),
                    ("fuel", real), ("x_mass", real * 2), ("B3", real * 2), ("B4", real * 2),
                    ("road", RoadState), ("road_on", b)]

    class System3State(ctypes.Structure):
        _fields_ = [("diag", DiagState), ("Uf", DiagFilter), ("x3", real * 2),
                    ("x4", (real * 2) * 4), ("x5", real * 2), ("x6", real * 2), ("x7", real * 2),
                    ("w", Speed), ("we6", Speed), ("we7", Speed), ("i5", Speed),
                    ("has_soc", b), ("soc_lp", real), ("engaged", i32), ("posed", b),
                    ("fuel", real), ("x_mass", real * 2), ("B3", real * 2), ("B4", real * 2),
                    ("B5", real * 2), ("B6", real * 2), ("B7", real * 2), ("x6w", real * 2),
                    ("x6i", real * 2), ("road", RoadState), ("road_on", b)]

    return (DiagState, DiagFilter, DiagResiduals, DiagOutputs, RoadState, System1State,
            System2State, System3State)


class CSystem:
    """A diagnosis system's ``init_state`` and ``step(state, x, usable)`` over
    src/system<number>.c (CSystem1: ecu_diag.systems.system1.System1's over src/system1.c,
    CSystem2 and CSystem3 alike): the state is a system<number>_state_t, x the tick's
    values by name, usable the mask of the messages not timed out (Tick.usable). step
    returns the system's one Outputs, as the Python's: its tests are views of the C's
    diag_outputs_t (floats of the library's real_t), written in place each tick. Also the
    attributes the ECU reads of a system: ``faults``, ``masks``, ``test_names``,
    ``n_tests``, ``all_faults``, ``J``, ``robust``, ``road``, ``needs``, and
    ``set_threshold``."""

    number = 0

    def __init__(self, core: Core, report=None):
        self.core, self.lib = core, core.lib
        # its own copy of the calibration, where a tester's 0x2E writes a threshold
        self._calibration = type(core.calibration).from_buffer_copy(core.calibration)
        self.cal = ctypes.byref(self._calibration)
        sc = self._common = getattr(self._calibration, f"system{self.number}").common
        self._state_t = getattr(core, f"system{self.number}_state_t")
        self._init = getattr(core.lib, f"system{self.number}_init")
        self._step = getattr(core.lib, f"system{self.number}_step")
        self.faults = [sc.faults[i].decode() for i in range(sc.n_faults)]
        self.n_tests = sc.n_tests
        self.test_names = [sc.tests[k].name.decode() for k in range(sc.n_tests)]
        self.masks = list(sc.masks[:sc.n_tests])
        self.all_faults = sc.all_faults
        self.robust, self.latch, self.road = sc.robust, sc.latch_alarms, sc.road
        self._J_key = "J_road" if sc.road else "J_robust" if sc.robust else "J"
        self.J = [getattr(sc.tests[k], self._J_key) for k in range(sc.n_tests)]
        self.needs = [sc.tests[k].needs for k in range(sc.n_tests)]
        self._names = core.com_values
        self._values = (core.real * len(self._names))()
        self._c_out = core.diag_outputs_t()
        self._refs = (self.cal, ctypes.byref(self._c_out))
        self._out = Outputs([self._c_out.tests[k] for k in range(self.n_tests)])
        self._data = (ctypes.c_uint8 * 8)()
        self.reports = 0                         # calls of the reporting function
        self._user_report = report
        self._report = core.diag_report_t(self._on_report)

    def _outputs(self) -> Outputs:
        o, c = self._out, self._c_out
        o.candidates, o.alarmed, o.gear = c.candidates, c.alarmed, c.gear
        return o

    def _on_report(self, ctx, out) -> None:
        self.reports += 1
        if self._user_report is not None:
            self._user_report(self._outputs())

    def packers(self) -> dict:
        """The status and candidates frames, packed by src/com_tx.c from the outputs of
        the last step, for ecu.Ecu's ``packed``: by message name, f(counter, tick) -> the
        frame's bytes (the Python's Packer's, byte for byte)."""
        lib, out, data, names = self.lib, ctypes.byref(self._c_out), self._data, self.core.tx_messages
        packers = {}
        for k, name in enumerate(names):
            if name.startswith("ECU_TEST_STATUS_"):
                packers[name] = lambda counter, tick, k=k, name=name: _packed(
                    lib.com_tx_test_status(k, out, counter, data), data, name)
        packers["ECU_CANDIDATES"] = lambda counter, tick: _packed(
            lib.com_tx_candidates(out, self.number, tick, counter, data), data, "ECU_CANDIDATES")
        return packers

    def set_threshold(self, k: int, J: float) -> None:
        """Test k's threshold J (the road on board's with the road, else the robust one on
        a robust system) from now on."""
        setattr(self._common.tests[k], self._J_key, J)
        self.J[k] = getattr(self._common.tests[k], self._J_key)

    def init_state(self):
        state = self._state_t()
        self._init(ctypes.byref(state))
        return state

    def step(self, state, x: Mapping[str, float], usable: int) -> Outputs:
        """One tick on ``x``: a Python Com's dict, or a CValues of this library's Com,
        whose array the C reads as it is."""
        if isinstance(x, CValues) and x.index is self.core.com_index:
            values = x.array
        else:
            values = self._values
            values[:] = [x[name] for name in self._names]
        self._step(self._refs[0], ctypes.byref(state), values, usable, self._refs[1],
                   self._report, None)
        return self._outputs()


class CSystem1(CSystem):
    number = 1


class CSystem2(CSystem):
    number = 2


class CSystem3(CSystem):
    number = 3
