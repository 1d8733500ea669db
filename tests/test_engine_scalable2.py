"""engine_scalable2 (spec 2.10.4): engine_scalable1 with the torque dynamics
d2T_out/dt2 = c1 (T - T_out) w^2 - c2 w dT_out/dt, c1 = 0.24, c2 = 0.882."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from plant_sim import models
from plant_sim.models import engine_scalable1 as s1
from plant_sim.models import engine_scalable2 as mod
from plant_sim.params import load_parameter_file, values

FILE = Path(__file__).parents[1] / "plant_sim/data/components/engine_scalable2.toml"

# step response at constant speed, per crank angle theta = w t (w in rad/s), from
# s^2 + c2 w s + c1 w^2 = 0:  sigma = c2 / 2 = 0.441, omega_d = sqrt(0.24 - 0.441^2) =
# sqrt(0.045519) = 0.213352, sigma / omega_d = 2.06701; damping ratio c2 / (2 sqrt(c1)) =
# 0.882 / 0.979796 = 0.9002.  1 - T_out/T = exp(-sigma th) (cos(wd th) + 2.06701 sin(wd th))
SIGMA, OMEGA_D = 0.441, 0.213352


def params():
    return {**values(load_parameter_file())["engine"], **values(load_parameter_file(FILE))["engine"]}


@pytest.fixture()
def eng():
    p = params()
    return models.create("engine", p["model"], p)


def respond(P, X, cmd, w, h, revolutions):
    """Step from T_out = 0 at rest: [(revolutions turned, 1 - T_out / T)] per step."""
    T = mod.demanded_torque(P, X, cmd, w)
    out, t = [], 0.0
    for _ in range(int(round(revolutions * 2.0 * math.pi / (w * h)))):
        mod.step(P, X, h, cmd, w)
        t += h
        out.append((w * t / (2.0 * math.pi), 1.0 - X.T_out / T))
    return out


def at(out, rev):
    return min(out, key=lambda o: abs(o[0] - rev))[1]


def test_is_a_complete_engine_with_only_c1_c2_of_its_own(eng):
    assert models.module_of("engine", "engine_scalable2") is mod
    own = values(load_parameter_file(FILE))["engine"]
    assert own == {"model": "engine_scalable2", "c1": 0.24, "c2": 0.882}
    assert (eng.J, eng.H, eng.w_idle, eng.rho_fuel) == (2.5, 42.7e6, 50.0, 832.0)
    assert eng.w_max == pytest.approx(2300.0 * math.pi / 30.0)     # full-load curve's end
    assert (eng.S.T_out, eng.S.dT_out) == (0.0, 0.0)


def test_controller_and_full_load_are_scalable1s(eng):
    P1 = s1.parameters(values(load_parameter_file())["engine"])
    for T, w in ((1000.0, 100.0), (0.0, 45.0), (0.5, 150.0), (5000.0, 130.0)):
        assert mod.local_controller(eng.P, T, w) == s1.local_controller(P1, T, w)
    assert mod.full_load_torque(eng.P, 1250.0 * math.pi / 30.0) == pytest.approx(3150.0)


def test_demand_is_scalable1s_torque_and_the_crank_torque_is_T_out(eng):
    X = eng.S
    cmd = mod.local_controller(eng.P, 1000.0, 100.0)     # (3.12.3) inverts T_ice exactly
    assert mod.demanded_torque(eng.P, X, cmd, 100.0) == pytest.approx(1000.0)
    X.T_out = 123.0
    assert mod.torque(eng.P, X, cmd, 100.0) == 123.0


def test_fuel_follows_the_command_at_once(eng):
    X = eng.S
    cmd = mod.local_controller(eng.P, 1000.0, 100.0)
    # T0(100) = k_T p_me0 = 0.00128304 * (47804.6 + 2.574668 * 100^2 + 20000) = 120.030 N m
    # fuel = (T + T0) w / (eta H) = 1120.030 * 100 / (0.5 * 42.7e6) = 5.24604e-3 kg/s,
    # whatever T_out is
    for T_out in (0.0, 500.0, 1000.0):
        X.T_out = T_out
        assert mod.fuel_rate(eng.P, X, cmd, 100.0) == pytest.approx(5.24604e-3, rel=1e-5)


def test_loss_power_is_fuel_power_not_at_the_crank(eng):
    X = eng.S
    cmd = mod.local_controller(eng.P, 1000.0, 100.0)
    # fuel power 1120.030 * 100 / 0.5 = 224006 W; T_out = 500: 224006 - 500 * 100 = 174006 W
    X.T_out = 500.0
    assert mod.loss_power(eng.P, X, cmd, 100.0) == pytest.approx(174006.0, rel=1e-5)
    # stationary, T_out = T: 224006 - 100000 = 124006 W = (1 - eta) 224006 + T0 w, scalable1's
    X.T_out = 1000.0
    assert mod.loss_power(eng.P, X, cmd, 100.0) == pytest.approx(124006.0, rel=1e-5)
    assert mod.loss_power(eng.P, X, cmd, 100.0) == pytest.approx(
        s1.loss_power(eng.P, s1.state({}), cmd, 100.0), rel=1e-12)


def test_one_euler_step_of_the_torque_dynamics(eng):
    X = eng.S
    X.T_out, X.dT_out = 100.0, 1000.0
    cmd = mod.local_controller(eng.P, 1000.0, 100.0)          # T = 1000 N m
    mod.step(eng.P, X, 1e-3, cmd, 100.0)                      # h |lambda| = 0.049: one step
    # T_out' = 100 + 1e-3 * 1000 = 101
    # dT' = 1000 + 1e-3 (0.24 * 900 * 100^2 - 0.882 * 100 * 1000) = 1000 + 2071.8 = 3071.8
    assert X.T_out == pytest.approx(101.0, rel=1e-12)
    assert X.dT_out == pytest.approx(3071.8, rel=1e-12)


def test_small_steps_follow_the_analytic_step_response(eng):
    # theta = 2 pi: exp(-2.77088) = 0.062607; wd th = 1.34053: cos 0.228238, sin 0.973605:
    #   0.062607 (0.228238 + 2.06701 * 0.973605) = 0.14028
    # theta = pi: exp(-1.38544) = 0.250214; wd th = 0.670264: cos 0.783724, sin 0.621109:
    #   0.250214 (0.783724 + 1.283838) = 0.51736
    out = respond(eng.P, eng.S, 30000.0, 100.0, 1e-5, 2.0)
    assert at(out, 0.5) == pytest.approx(0.51736, abs=1e-3)
    assert at(out, 1.0) == pytest.approx(0.14028, abs=1e-3)


@pytest.mark.slow
def test_about_two_crank_revolutions_to_stationarity(eng):
    # spec 2.10.4: "about two crank shafts ... to reach stationarity". After one revolution
    # 14 % of the step is still to come (above); after two, theta = 4 pi: exp(-5.54177) =
    # 0.0039196, wd th = 2.68106: cos -0.895815, sin 0.444427:
    #   0.0039196 (-0.895815 + 0.918637) = 8.9e-5.
    # Overshoot after that at most exp(-pi sigma / wd) = exp(-6.4936) = 0.0015. The same per
    # revolution at any speed: the time scale is 1/w.
    for w in (50.0, 200.0):
        X = mod.state({})
        out = respond(eng.P, X, 30000.0, w, 1e-5 * 100.0 / w, 3.0)
        assert at(out, 1.0) == pytest.approx(0.14028, abs=1e-3)
        assert abs(at(out, 2.0)) < 1e-3
        assert max(abs(e) for r, e in out if r >= 2.0) < 0.002
        # within 1 % from 1.67 revolutions on: settled between one and a half and two
        settled = max(r for r, e in out if abs(e) > 0.01)
        assert 1.5 < settled < 2.0


def test_solver_step_is_one_stable_euler_step_at_250_rad_s(eng):
    # h = 1/640 s, w = 250 rad/s: h lambda = 0.0015625 * 250 * (-0.441 +- 0.213352 j) =
    # -0.172266 +- 0.083341 j, |1 + h lambda| = |0.827734 +- 0.083341 j| = 0.8319 < 1
    assert mod.substeps(eng.P, 1.0 / 640.0, 250.0) == 1
    out = respond(eng.P, eng.S, 30000.0, 250.0, 1.0 / 640.0, 4.0)
    assert max(abs(e) for r, e in out if r >= 2.0) < 0.005      # Euler's 0.3 % overshoot
    assert abs(out[-1][1]) < 1e-3


def test_long_steps_are_split_so_they_stay_stable(eng):
    # h = 1/80 s, w = 300 rad/s: h lambda = -1.65375 +- 0.80007 j, |1 + h lambda| =
    # |-0.65375 +- 0.80007 j| = 1.0332 > 1: one Euler step would diverge. Sub-steps:
    # h sqrt(c1) w / 0.25 = 0.0125 * 0.489898 * 300 / 0.25 = 7.35 -> 8
    assert mod.substeps(eng.P, 1.0 / 80.0, 300.0) == 8
    out = respond(eng.P, eng.S, 30000.0, 300.0, 1.0 / 80.0, 20.0)
    assert max(abs(e) for r, e in out if r >= 2.0) < 0.005
    assert abs(out[-1][1]) < 1e-6
    assert mod.substeps(eng.P, 1.0 / 80.0, float("nan")) == mod.MAX_SUBSTEPS


def test_a_stopped_engine_keeps_its_torque(eng):
    X = eng.S
    X.T_out, X.dT_out = 50.0, 0.0
    mod.step(eng.P, X, 0.01, 30000.0, 0.0)           # w = 0: no dynamics in (2.10.4)
    assert (X.T_out, X.dT_out) == (50.0, 0.0)
