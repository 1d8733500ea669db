"""Each function of the C core against its Python original, on hypothesis-generated inputs
over the physical ranges: the double build within 1e-12 relative (it does the Python's
operations in its order, so it is bit for bit equal wherever measured), the float build
within the tolerance stated per function, as measured; the CRC, the counter, isolation and
Validity exactly."""

from __future__ import annotations

import functools
import math
import struct

import pytest
from hypothesis import HealthCheck, assume, example, given, settings, target, strategies as st

from ecu_diag import equations, truck_model
from ecu_diag.calibration import load_calibration
from ecu_diag.core.binding import REAL_EQUATIONS
from ecu_diag.driveline import Driveline, ResidualFilter, Validity
from ecu_diag.isolation import candidates
from ecu_diag.systems import road
from truckbus import e2e

CAL = load_calibration()
MODEL = CAL["model"]
DOUBLE_RTOL = 1e-12
# The float build: |C - Python| <= rtol max(|Python|, scale), scale the size of the terms
# the result is made of (a number: a floor in the result's unit; None: given per example).
# rtol is about twice the largest difference measured (the comment: over 2000 examples of
# these strategies each, with hypothesis' targeting, and the examples of _run). The Python
# runs in double on the same float32 inputs; the float build holds its constants rounded.
# a floor on the size of a float result and its terms, in their unit: below float's smallest
# normal number (2^-126) a product is subnormal and keeps fewer digits (h = 1e-20 A: h^2 is
# 5e-5 off, and -h + sqrt(h^2) 2.7e-26 A instead of 0), and a root of one of its square
# root, so 1e-15 (A, V, N m, ...) floors both; no physical quantity here is that small
TINY = 1e-15
FLOAT_TOL = {
    "cusum_step": (3e-7, None),                 # 1.1e-7 of T + |r| + nu
    "em_current": (3e-7, None),                 # 1.0e-7 of (|U| + k_a |w|) / R
    "em_torque": (3e-7, None),                  # 1.4e-7
    "em_voltage": (2e-7, None),                 # 7.7e-8 of R |I| + k_a |w|
    "em_speed": (3e-7, None),                   # 1.0e-7 of (|U| + R |I|) / k_a
    "battery_current_of_em": (2e-7, 1e-3),      # 8.4e-8; floor 1 mA
    "em_current_of_battery": (2e-7, 1e-3),      # 8.6e-8; floor 1 mA
    "battery_voltage": (2e-7, None),            # 5.9e-8 of E + R |I|
    "battery_current_of_voltage": (2e-7, None),  # 7.8e-8 of (E + U) / R
    "lowpass": (2e-7, None),                    # 9.3e-8 of |y| + |u|
    "roots": (3e-7, None),                      # 1.1e-7 of h^2 + |P|, and of |h| + sqrt(disc)
    "interp": (5e-7, None),                     # 2.3e-7 of the table's largest |y|
    "battery_current": (1e-3, 1e-3),            # 3.1e-4 at the double root; floor 1 mA
    "battery_current_bound": (1e-3, 1e-3),      # 3.7e-4 with U just above U_min; floor 1 mA
    "em_torque_bound": (6e-7, 1e-3),            # 2.9e-7; floor 1 mN m
    "power_balance_bound": (5e-7, 1e-3),        # 2.3e-7; floor 1 mN m V
    "a": (3e-7, 1e-3),                          # 1.3e-7
    "T_ice": (5e-7, None),                      # 2.0e-7 of the fuel and friction terms
    "fuel_rate": (3e-7, 1e-9),                  # 1.2e-7; floor 1 ug/s
    "b": (5e-7, None),                          # 1.9e-7 of its terms' sizes
    "road_bound": (6e-7, None),                 # 2.9e-7 of the force before m g C_r
    "residual_filter": (2e-6, None),            # 6.4e-7 of alpha a |w| + |b|, 50 ticks
    "road_torque": (3e-7, 1e-3),                # 1.1e-7; floor 1 mN m
    "road_inertia": (4e-7, None),               # 1.6e-7 of J_side u^2 + c_mass m g k
}
# solve2 in float: |d theta| within FLOAT_SOLVE2 times the system's condition of the
# largest |theta| (on systems of condition at most 1e4): 9.2e-8 measured
FLOAT_SOLVE2 = 3e-7
FLT_MIN = 1.1754943508222875e-38        # float's smallest normal number


def f32(x: float) -> float:
    return struct.unpack("f", struct.pack("f", x))[0]


def reals(numeric: str, lo: float, hi: float):
    """Floats in [lo, hi] the build can take exactly (lo and hi exact in float32)."""
    return st.floats(lo, hi, width=64 if numeric == "double" else 32, allow_subnormal=False)


class Agreement:
    """The largest difference of one function's C results from the Python's, relative to
    the result (double) or to max(|result|, scale) (float)."""

    def __init__(self, name: str, numeric: str):
        self.name, self.numeric = name, numeric
        self.rtol, self.scale = (DOUBLE_RTOL, 0.0) if numeric == "double" else FLOAT_TOL[name]
        self.worst = self.example = 0.0

    def see(self, c: float, p: float, what: str = "", scale: float | None = None) -> None:
        d = abs(c - p)
        ref = abs(p) if self.numeric == "double" else max(abs(p), self.scale or scale, TINY)
        rel = d / ref if ref else (0.0 if d == 0.0 else float("inf"))
        self.worst, self.example = max(self.worst, rel), max(self.example, rel)
        assert rel <= self.rtol, (
            f"{self.name} ({self.numeric}{what}): C {c!r}, Python {p!r}, difference {d:.3g}, "
            f"{rel:.3g} relative; the largest measured so far {self.worst:.3g}")

    def done(self) -> None:
        print(f"\n{self.name} {self.numeric}: largest difference {self.worst:.3g} relative")
        assert self.worst <= self.rtol, (
            f"{self.name} ({self.numeric}): measured largest difference {self.worst:.3g} relative, "
            f"more than {self.rtol:g}")


NUMERIC = pytest.mark.parametrize("numeric", ["double", "float"])
EXAMPLES = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _run(check, name: str, numeric: str, *strategies, examples=()) -> None:
    """check(agreement, *args) over the strategies' tuples, and over ``examples`` (inputs
    where the float build is known to lose most, so the measured figure holds them)."""
    agreement = Agreement(name, numeric)

    @EXAMPLES
    @given(st.tuples(*strategies))
    def run(args):
        agreement.example = 0.0
        check(agreement, *args)
        target(min(agreement.example, 1.0), label=name)     # search for the largest

    for args in examples:
        run = example(args)(run)
    run()
    agreement.done()


# -- e2e: exactly ---------------------------------------------------------------------------

@NUMERIC
def test_crc_of_random_frames_equals_the_pythons(cores, numeric):
    core = cores[numeric]
    assert core.crc8_sae_j1850(b"123456789") == 0x4B

    @EXAMPLES
    @given(st.binary(max_size=64), st.integers(0, 70))
    def run(data, crc_index):
        assert core.crc8_sae_j1850(data) == e2e.crc8_sae_j1850(data)
        assert core.frame_crc(data, crc_index) == e2e.frame_crc(data, crc_index)

    run()


@NUMERIC
def test_alive_counter_equals_the_pythons(cores, numeric):
    assert [cores[numeric].next_counter(c) for c in range(16)] == [e2e.next_counter(c) for c in range(16)]


# -- isolation: exactly ---------------------------------------------------------------------

@NUMERIC
def test_isolation_equals_the_pythons(cores, numeric):
    core = cores[numeric]
    masks32 = st.integers(0, 2**32 - 1)

    @EXAMPLES
    @given(masks32, st.lists(masks32, max_size=32), masks32)
    def run(alarmed, masks, all_faults):
        assert core.candidates(alarmed, masks, all_faults) == candidates(alarmed, masks, all_faults)

    run()


# -- CUSUM ----------------------------------------------------------------------------------

@pytest.mark.slow
@NUMERIC
def test_cusum_step_equals_the_pythons(cores, numeric):
    core = cores[numeric]

    def check(a, T, r, nu):
        a.see(core.equations.cusum_step(T, r, nu), equations.cusum_step(T, r, nu),
              scale=T + abs(r) + nu)

    _run(check, "cusum_step", numeric, reals(numeric, 0, 1e4), reals(numeric, -1e4, 1e4),
         reals(numeric, 0, 1e3))


# -- truck_model ----------------------------------------------------------------------------

@pytest.mark.slow
@NUMERIC
def test_interp_equals_the_pythons_in_the_calibrations_table(cores, numeric):
    core = cores[numeric]
    rd = (lambda x: x) if numeric == "double" else f32
    xs, ys = [rd(x) for x in MODEL["soc_table"]], [rd(y) for y in MODEL["U_oc_table"]]

    def check(a, x):
        a.see(core.interp(x, xs, ys), truck_model.interp(x, xs, ys), scale=max(map(abs, ys)))

    _run(check, "interp", numeric, reals(numeric, -0.5, 1.5))


@pytest.mark.slow
@NUMERIC
def test_interp_equals_the_pythons_in_any_increasing_table(cores, numeric):
    core = cores[numeric]

    def check(a, x, steps, ys):
        xs = [steps[0]]
        for s in steps[1:]:
            xs.append(xs[-1] + s)
        if numeric == "float":
            xs = [f32(v) for v in xs]
        ys = ys[:len(xs)] + [0.0] * (len(xs) - len(ys))
        assume(len(set(xs)) == len(xs))      # the sums may meet in float32
        a.see(core.interp(x, xs, ys), truck_model.interp(x, xs, ys), scale=max(map(abs, ys)))

    _run(check, "interp", numeric, reals(numeric, -100, 100),
         st.lists(reals(numeric, 0.5, 20), min_size=1, max_size=16),
         st.lists(reals(numeric, -1e3, 1e3), min_size=1, max_size=16))


@pytest.mark.slow
@NUMERIC
def test_battery_current_equals_the_pythons(cores, numeric):
    core = cores[numeric]

    def check(a, P, E_oc, R, U_min, I_max):
        a.see(core.equations.battery_current(P, E_oc, R, U_min, I_max),
              equations.battery_current(P, E_oc, R, U_min, I_max))

    # P = I U: +-300 A at up to 800 V; R: a pack of 1..128 cells of 1..8 mohm. The example:
    # P next to E_oc^2 / 4R, the double root, where sqrt(disc) takes float's error of disc
    # as its square root
    _run(check, "battery_current", numeric, reals(numeric, -2.4e5, 2.4e5), reals(numeric, 0, 800),
         reals(numeric, 2**-10, 1), reals(numeric, 2**-4, 1), reals(numeric, 1, 600),
         examples=[(97737.2421875, 380.8563232421875, 0.3710241913795471, 0.0625, 600.0)])


@pytest.mark.slow
@NUMERIC
def test_battery_current_bound_equals_the_pythons(cores, numeric):
    core = cores[numeric]
    d = reals(numeric, 0, 0.5)

    def check(a, I_em, w_em, I_b, E_oc, R, k_a, R_pack, d_R, d_ka, d_Ri, U_min):
        a.see(core.battery_current_bound(I_em, w_em, I_b, E_oc, R, k_a, R_pack, d_R, d_ka, d_Ri, U_min),
              truck_model.battery_current_bound(I_em, w_em, I_b, E_oc, R, k_a, R_pack, d_R, d_ka, d_Ri,
                                                U_min))

    # the example: U = E_oc - 2 R_pack I_b just above U_min, float's error of E_oc over U
    _run(check, "battery_current_bound", numeric, reals(numeric, -300, 300), reals(numeric, -300, 300),
         reals(numeric, -300, 300), reals(numeric, 0, 800), reals(numeric, 2**-7, 1),
         reals(numeric, 0.25, 4), reals(numeric, 2**-10, 1), d, d, d, reals(numeric, 2**-4, 1),
         examples=[(-102.81747436523438, 13.5960111618042, 263.76416015625, 520.7271118164062,
                    0.38316136598587036, 2.0597407817840576, 0.986954391002655, 0.364931583404541,
                    0.4662396013736725, 0.11081460863351822, 0.07319753617048264)])


@pytest.mark.slow
@NUMERIC
def test_em_torque_bound_equals_the_pythons(cores, numeric):
    core = cores[numeric]
    d = reals(numeric, 0, 0.5)

    def check(a, T, w_em, k_i, k_a, R, d_R, d_ki, d_ka):
        a.see(core.em_torque_bound(T, w_em, k_i, k_a, R, d_R, d_ki, d_ka),
              truck_model.em_torque_bound(T, w_em, k_i, k_a, R, d_R, d_ki, d_ka))

    _run(check, "em_torque_bound", numeric, reals(numeric, -1600, 1600), reals(numeric, -300, 300),
         reals(numeric, 0.25, 4), reals(numeric, 0.25, 4), reals(numeric, 2**-7, 1), d, d, d)


@pytest.mark.slow
@NUMERIC
def test_power_balance_bound_equals_the_pythons(cores, numeric):
    core = cores[numeric]
    d = reals(numeric, 0, 0.5)

    def check(a, I_b, U_b, k_i, R_pack, d_ki, d_Ri):
        a.see(core.power_balance_bound(I_b, U_b, k_i, R_pack, d_ki, d_Ri),
              truck_model.power_balance_bound(I_b, U_b, k_i, R_pack, d_ki, d_Ri))

    _run(check, "power_balance_bound", numeric, reals(numeric, -300, 300), reals(numeric, 0, 800),
         reals(numeric, 0.25, 4), reals(numeric, 2**-10, 1), d, d)


# -- the EM and the battery: (2.3), (2.4) ---------------------------------------------------

# each function, its arguments' strategies (of a numeric) and the size of its terms
_SPEED, _VOLT, _CURRENT = (-300, 300), (-600, 600), (-300, 300)
SIMPLE = {
    "em_current": (((-600, 600), _SPEED, (0.25, 4), (1, 128)),
                   lambda U, w, k_a, g: (abs(U) + k_a * abs(w)) * g),
    "em_torque": (((-600, 600), _SPEED, (0.25, 4), (0.25, 4), (1, 128)),
                  lambda U, w, k_i, k_a, g: k_i * (abs(U) + k_a * abs(w)) * g),
    "em_voltage": ((_CURRENT, _SPEED, (2**-7, 1), (0.25, 4)),
                   lambda I, w, R, k_a: R * abs(I) + k_a * abs(w)),
    "em_speed": (((-600, 600), _CURRENT, (2**-7, 1), (0.25, 4)),
                 lambda U, I, R, g: (abs(U) + R * abs(I)) * g),
    "battery_current_of_em": ((_CURRENT, _VOLT, (0, 800), (2**-4, 1), (1, 600)),
                              lambda I, U, Ub, U_min, I_max: 0.0),
    "em_current_of_battery": ((_CURRENT, (0, 800), (1, 600)), lambda I, U, Uf: 0.0),
    "battery_voltage": (((0, 800), (2**-10, 1), _CURRENT), lambda E, R, I: E + R * abs(I)),
    "battery_current_of_voltage": (((0, 800), (0, 800), (1, 1024)),
                                   lambda E, U, g: (E + U) * g),
    "lowpass": (((-1e4, 1e4), (-1e4, 1e4), (0, 1)), lambda y, u, g: abs(y) + abs(u)),
}


@pytest.mark.slow
@NUMERIC
@pytest.mark.parametrize("name", SIMPLE)
def test_the_em_and_battery_equations_equal_the_pythons(cores, numeric, name):
    f_c, f_py = getattr(cores[numeric].equations, name), getattr(equations, name)
    ranges, terms = SIMPLE[name]

    def check(a, *args):
        a.see(f_c(*args), f_py(*args), scale=terms(*args))

    _run(check, name, numeric, *(reals(numeric, lo, hi) for lo, hi in ranges))


@pytest.mark.slow
@NUMERIC
def test_the_roots_of_4_8_equal_the_pythons(cores, numeric):
    eq = cores[numeric].equations

    def check(a, h, P, inner, outer):
        disc_c, disc_py = eq.root_discriminant(h, P, inner), equations.root_discriminant(h, P, inner)
        a.see(disc_c, disc_py, ", discriminant", scale=h * h + abs(P))
        if disc_py > 0.0 and disc_c > 0.0:
            a.see(eq.em_current_root(h, disc_py, outer), equations.em_current_root(h, disc_py, outer),
                  ", root", scale=abs(h) + math.sqrt(disc_py))

    # the examples: h^2 below float's smallest normal number, and h^2 of its smallest normal
    # number, which underflows to 0 (see TINY)
    _run(check, "roots", numeric, reals(numeric, -300, 300), reals(numeric, -1e5, 1e5),
         st.sampled_from([1, -1]), st.sampled_from([1, -1]),
         examples=[(f32(1e-20), 0.0, 1, 1), (2.0 ** -126, 0.0, 1, 1)])


# -- (3.12.3), (4.2) over the calibration's Driveline ----------------------------------------

PY_DL = Driveline(MODEL)
RATIOS = st.sampled_from([0.0, *MODEL["ratios"]])


@pytest.mark.slow
@NUMERIC
def test_wheel_torque_a_equals_the_pythons(cores, numeric):
    core = cores[numeric]
    dl = core.driveline()

    def check(a, u, m):
        a.see(core.equations.wheel_torque_a(dl, u, m), equations.wheel_torque_a(PY_DL, u, m))

    _run(check, "a", numeric, RATIOS, reals(numeric, 2e4, 6e4))


@pytest.mark.slow
@NUMERIC
def test_engine_torque_and_fuel_rate_equal_the_pythons(cores, numeric):
    core = cores[numeric]
    dl, eq = core.driveline(), core.equations
    fuel, w_ice = reals(numeric, 0, 130000), reals(numeric, -300, 300)

    def check_T(a, ice_controller, w):
        friction = (PY_DL.fa + PY_DL.fb * w * w + PY_DL.p_me0g) * PY_DL.k_friction
        a.see(eq.engine_torque(dl, ice_controller, w), equations.engine_torque(PY_DL, ice_controller, w),
              scale=ice_controller * PY_DL.k_fuel + friction)

    def check_fuel(a, ice_controller, w):
        a.see(eq.fuel_rate(dl, ice_controller, w), equations.fuel_rate(PY_DL, ice_controller, w))

    _run(check_T, "T_ice", numeric, fuel, w_ice)
    _run(check_fuel, "fuel_rate", numeric, fuel, w_ice)


@pytest.mark.slow
@NUMERIC
def test_wheel_torque_b_equals_the_pythons(cores, numeric):
    core = cores[numeric]
    dl = core.driveline()
    speed = reals(numeric, -300, 300)

    def check(a, u, m, w_gb, w_ice, T_ice, T_em, T_brake_control):
        # the size of its terms: road and brake through the final gear, torques through u_gb
        w_w = w_gb * PY_DL.inv_u_f
        road = PY_DL.drag * w_w * w_w + m * PY_DL.roll + T_brake_control
        torques = PY_DL.T_loss0 + PY_DL.c_loss * abs(w_ice) + abs(T_ice) + abs(T_em)
        a.see(core.equations.wheel_torque_b(dl, u, m, w_gb, w_ice, T_ice, T_em, T_brake_control),
              equations.wheel_torque_b(PY_DL, u, m, w_gb, w_ice, T_ice, T_em, T_brake_control),
              scale=road * PY_DL.inv_u_em_u_f + u * torques * PY_DL.inv_eta * PY_DL.inv_u_em)

    _run(check, "b", numeric, RATIOS, reals(numeric, 2e4, 6e4), speed, speed,
         reals(numeric, -1000, 3000), reals(numeric, -1600, 1600), reals(numeric, 0, 130000))


@pytest.mark.slow
@NUMERIC
def test_road_bound_equals_the_pythons(cores, numeric):
    core = cores[numeric]
    dl = core.driveline()
    d = reals(numeric, 0, 0.5)

    def check(a, m, d_m, d_Cr, grade):
        # the size of its terms: the force before the model's m g C_r is taken off
        force = m * PY_DL.g * (1.0 + d_m) * (PY_DL.C_r * (1.0 + d_Cr) + grade)
        a.see(core.road_bound(dl, m, d_m, d_Cr, grade), truck_model.road_bound(PY_DL, m, d_m, d_Cr, grade),
              scale=force * PY_DL.r_w / PY_DL.u_em_u_f)

    _run(check, "road_bound", numeric, reals(numeric, 2e4, 6e4), d, d, d)


@pytest.mark.slow
@NUMERIC
def test_residual_filter_equals_the_pythons_tick_by_tick(cores, numeric):
    core = cores[numeric]
    rd = float if numeric == "double" else f32
    tick = st.tuples(reals(numeric, -1e5, 1e5), reals(numeric, -300, 300))

    def check(a, alpha, dt, input_tau, a_, w_init, b0, ticks):
        py = ResidualFilter(alpha, dt, input_tau)
        # the C filter with the Python's constants (rounded by a float build)
        c = core.residual_filter(py.alpha, py.e, py.g)
        py.alpha, py.e, py.g = rd(py.alpha), rd(py.e), rd(py.g)
        # the state's range (ecu_diag.driveline): alpha a |w| + |b| over the ticks
        scale = max(py.alpha * a_ * abs(w) + abs(b) for b, w in [(b0, w_init), *ticks])
        st_py = equations.residual_filter_init(py, a_, w_init, b0)
        st_c = core.equations.residual_filter_init(c, a_, w_init, b0)
        for x_c, x_py in zip(st_c, st_py):
            a.see(x_c, x_py, ", init", scale)
        for k, (b, w) in enumerate(ticks):
            r_c, *st_c = core.equations.residual_filter_step(c, *st_c, a_, b, w)
            r_py, *st_py = equations.residual_filter_step(py, *st_py, a_, b, w)
            a.see(r_c, r_py, f", r at tick {k}", scale)
            for x_c, x_py in zip(st_c, st_py):
                a.see(x_c, x_py, f", state at tick {k}", scale)

    _run(check, "residual_filter", numeric, reals(numeric, 2**-6, 1), reals(numeric, 2**-10, 2**-3),
         st.one_of(st.just(0.0), reals(numeric, 2**-4, 16)), reals(numeric, 0, 3000),
         reals(numeric, -300, 300), reals(numeric, -1e5, 1e5), st.lists(tick, max_size=50))


def test_residual_filter_of_the_calibration_is_the_pythons(cores):
    for n in (2, 3):
        sc = CAL[f"system{n}"]
        py = ResidualFilter(sc["alpha"], CAL["com"]["tick_period"], sc["input_tau_s"])
        rf = getattr(cores["double"].calibration, f"system{n}").dynamic.rf
        assert (rf.alpha, rf.e, rf.g) == (py.alpha, py.e, py.g)


@pytest.mark.slow
@NUMERIC
def test_validity_equals_the_pythons_exactly(cores, numeric):
    core = cores[numeric]

    @EXAMPLES
    @given(st.integers(0, 400), st.integers(0, 1000),
           st.lists(st.tuples(st.booleans(), st.integers(1, 1500)), max_size=8))
    def run(delay, holdoff, runs):
        py = Validity(1.0, float(delay), float(holdoff))
        assert (py.delay, py.holdoff) == (delay, holdoff)
        c = core.validity(delay, holdoff)
        n_py = n_c = 0
        for engaged, ticks in runs:
            for _ in range(ticks):
                out_c, out_py = c.step(n_c, engaged), py.step(n_py, engaged)
                assert out_c == out_py
                n_c, n_py = out_c[0], out_py[0]

    run()


@NUMERIC
def test_validity_counter_saturates_without_overflow(cores, numeric):
    c = cores[numeric].validity(3, 5)
    assert c.step(2**31 - 1, True) == (9, True, False, True)
    assert c.step(9, False) == (0, False, False, False)


# -- the road on board: (4.2) with the road measured, and the learning's solve2 ---------------

@pytest.mark.slow
@NUMERIC
def test_road_torque_and_inertia_equal_the_pythons(cores, numeric):
    core = cores[numeric]
    dl, eq = core.driveline(), core.equations
    g, k_pitch = PY_DL.g, CAL["road"]["pitch_gradient"]

    def check_torque(a, m, s):
        a.see(eq.road_torque(dl, m, s), equations.road_torque(PY_DL, m, s))

    def check_inertia(a, u, m, k):
        # the size of its terms: the gearbox side's and the pitch's
        a.see(eq.road_inertia(dl, u, m, k), equations.road_inertia(PY_DL, u, m, k),
              scale=PY_DL.J_side_em * u * u + PY_DL.c_mass * m * g * k)

    # m over the bus's range (PLANT_ROAD's 0..65535 kg, 0 an empty scale's), s a_x's
    # +-15 m/s^2 (or g sin(grade)); the examples: the calibration's pitch gradient, and
    # no gear, where the pitch's term alone is left
    _run(check_torque, "road_torque", numeric, reals(numeric, 0, 65535), reals(numeric, -15, 15),
         examples=[(0.0, 1.0), (40000.0, 0.0), (65535.0, -15.0)])
    _run(check_inertia, "road_inertia", numeric, RATIOS, reals(numeric, 0, 65535),
         reals(numeric, 0, 2**-7), examples=[(0.0, 40000.0, f32(k_pitch)), (1.0, 0.0, 0.0)])


def _normal_equations(rows: list[tuple[float, float, float]]) -> tuple[list, list]:
    """S (upper triangle of sum f f^T) and Sr (sum f r) as RoadLearner.learn sums them."""
    S, Sr = [0.0] * 3, [0.0] * 2
    for f0, f1, r in rows:
        S[0] += f0 * f0
        S[1] += f0 * f1
        S[2] += f1 * f1
        Sr[0] += f0 * r
        Sr[1] += f1 * r
    return S, Sr


def _condition(S: list[float]) -> float:
    import numpy as np
    a00, a01, a11 = S
    w = np.abs(np.linalg.eigvalsh(np.array([[a00, a01], [a01, a11]])))
    return float(w.max() / w.min()) if w.min() > 0.0 else math.inf


@pytest.mark.slow
@NUMERIC
def test_solve2_equals_the_pythons(cores, numeric):
    """solve2 on normal equations summed as the learning sums them, singular ones (a
    regressor that stays 0, as f1 when the EM never pulls, two proportional ones, nothing
    summed) included: the double build the Python's theta, or None, exactly; the float
    build the same for a system of condition at most 1e4, and within FLOAT_SOLVE2 times the
    condition of the largest |theta| (its inputs rounded to float, the Python's then solved
    in double), where neither the sums nor theta are subnormal in float."""
    core = cores[numeric]
    rd = float if numeric == "double" else f32
    row = st.tuples(*(reals(numeric, -1e4, 1e4) for _ in range(3)))
    worst = [0.0]

    @EXAMPLES
    @given(st.lists(row, max_size=40))
    @example([])
    @example([(1.0, 0.0, 3.0), (2.0, 0.0, 1.0), (0.5, 0.0, -2.0)])
    @example([(1.0, 2.0, 3.0), (2.0, 4.0, 1.0), (-1.0, -2.0, -2.0)])
    @example([(1.0, 0.0, 1.0), (0.0, 1.0, 2.0)])
    def run(rows):
        S, Sr = _normal_equations(rows)
        S, Sr = [rd(v) for v in S], [rd(v) for v in Sr]
        py, c = road.solve2(S, Sr), core.solve2(S, Sr)
        if numeric == "double":
            assert c == py, (S, Sr, c, py)
            return
        cond = _condition(S)
        if cond > 1e4 or py is None or c is None:
            assume(False)            # near singular: float's decision is float's own
        big = max(map(abs, py))
        if 0.0 < big < FLT_MIN or 0.0 < min(abs(v) for v in S + Sr if v) < FLT_MIN:
            assume(False)            # float's subnormals carry fewer than its 24 bits
        d = max(abs(x - y) for x, y in zip(c, py)) / (big * cond) if big else 0.0
        worst[0] = max(worst[0], d)
        assert d <= FLOAT_SOLVE2, (S, Sr, c, py, cond)

    run()
    print(f"\nsolve2 {numeric}: largest difference {worst[0]:.3g} of the condition times |theta|")
    if numeric == "double":
        assert core.solve2([0.0] * 3, [0.0] * 2) is None
        assert core.solve2([1.0, 0.0, 0.0], [1.0, 1.0]) is None



# -- the edges: zero, negative, infinite and NaN inputs --------------------------------------

EDGES = (0.0, -2.5, 2.5, math.inf, -math.inf, math.nan)
NORMAL = 1.5            # the other inputs' value while one or two are at an edge


def _edge_inputs(n: int):
    """Every input at every edge with the others at NORMAL, and every pair of inputs at
    every pair of edges."""
    for i in range(n):
        for x in EDGES:
            yield tuple(x if k == i else NORMAL for k in range(n))
    for i in range(n):
        for j in range(i + 1, n):
            for x in EDGES:
                for y in EDGES:
                    yield tuple(x if k == i else y if k == j else NORMAL for k in range(n))


def _same(c: float, p: float, numeric: str) -> bool:
    """The same value; NaN for NaN; in float within its rounding."""
    if math.isnan(p) or math.isnan(c) or math.isinf(p) or math.isinf(c):
        return (math.isnan(c) and math.isnan(p)) or c == p
    return c == p if numeric == "double" else abs(c - p) <= 1e-6 * max(abs(p), 1.0)


def _shared_equations(core):
    """(name, C function, Python function, number of real inputs) of every equation both
    cores have; those of the Driveline take the calibration's, and the roots both signs."""
    eq, dl = core.equations, core.driveline()
    out = [(n, getattr(eq, n), getattr(equations, n), k) for n, k in REAL_EQUATIONS.items()]
    for n, k in (("engine_torque", 2), ("fuel_rate", 2), ("wheel_torque_a", 2),
                 ("wheel_torque_b", 7), ("road_torque", 2), ("road_inertia", 3)):
        out.append((n, functools.partial(getattr(eq, n), dl),
                    functools.partial(getattr(equations, n), PY_DL), k))
    for sign in (1, -1):
        for n in ("root_discriminant", "em_current_root"):
            out.append((f"{n} {sign:+d}", lambda *a, f=getattr(eq, n), s=sign: f(*a, s),
                        lambda *a, f=getattr(equations, n), s=sign: f(*a, s), 2))
    return out


@NUMERIC
def test_every_shared_equation_agrees_at_zero_negative_infinite_and_nan_inputs(cores, numeric):
    """Python and C take the same guards: where one divides by zero, takes a root of a
    negative number or meets inf or NaN, the other gives the same, and neither raises."""
    differ = []
    for name, c_fn, py_fn, n in _shared_equations(cores[numeric]):
        for args in _edge_inputs(n):
            c = c_fn(*args)
            try:
                p = py_fn(*args)
            except (ArithmeticError, ValueError) as exc:
                differ.append(f"{name}{args}: C {c!r}, Python raises {exc!r}")
                continue
            if not _same(c, p, numeric):
                differ.append(f"{name}{args}: C {c!r}, Python {p!r}")
    assert not differ, f"{len(differ)} differ:\n" + "\n".join(differ[:40])
