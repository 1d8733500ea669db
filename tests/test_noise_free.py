"""Without sensor noise every residual of every system stays within a stated physical
tolerance of zero while its test is valid: the check that calibration cannot give.

The thresholds are calibrated on fault-free runs of the same plant, so a fixed error in
an ECU equation would be absorbed into nu and J. Here the plant drives all of FTP75
(every gear) with all noise powers at zero; its frames are encoded and decoded as on
the bus, and the three systems run on the decoded ticks (the ECU never feeds back into
the plant, so one run serves all three), on the Python reference and on the C core's
double and float32 builds (--core c, c-float).

Tolerances, per test and gear (u = u_gb(gear), the half-LSB q of each DBC signal):
q_w = 0.01 rad/s (w_gb), q_T = 0.025 N m (T_em), q_U = 0.01 V (U_em, U_em_control),
q_I = 0.01 A (I_batt), q_Iem = 0.025 A (I_em), q_Ub = 0.005 V (U_batt_a/b); k_i 0.873
N m/A, k_a 0.9 V s/rad, R_em 0.2 ohm, n R_i 0.096 ohm. Operating maxima used for the
sensitivities: |U| <= 280 V (32 x 8.7 V), U_batt >= 210 V, |I_em| <= 400 A, |T_em| <= 400 N m.
- T1 (U_em_control - U_em; U_batt_a - U_batt_b): both sides are one value quantised by
  the same signal scale, so 0 within one LSB: 2 q_U, 2 q_Ub.
- System 1 T2: q_T + (k_i/R) q_U + (k_a k_i/R) u q_w = 0.069 + 0.0393 u N m.
- System 1 T3 = System 2 T2: dI/dI_em q_Iem + dI/dw u q_w + q_I with dI/dI_em <=
  (280 + 80)/210 and dI/dw <= 400 k_a / 210: 0.053 + 0.0171 u A, plus the SoC term below.
- System 1 T4: |U_f| q_T + |T_em| q_U + (U_batt + n R_i I) k_i q_I = 7.0 + 4.0 + 2.7 N m V.
- System 2 T5: q_U + R q_Iem + k_a u q_w = 0.015 + 0.009 u V.
- System 3 T2: (1 + n R_i I_b / U_b) q_Ub + n R_i (|U_f| / U_b)(q_U + k_a u q_w) / R:
  0.012 + 0.0043 u V, plus the SoC term.
- SoC term (System 1 T3, System 2 T2, System 3 T2): the bus's SoC_est is the battery
  controller's 80 Hz integral of the sampled current (3.12.3), the plant's SoC its 640 Hz
  integral; their largest difference e over the run, measured here, moves U_oc by at
  most n max|dU_oc/dSoC| e = 32 x 9 V x e (the U_oc table's steepest step), and that
  enters T2 of System 3 whole and T3 of System 1 through I = P / U: times 1.5 A/V.
- The dynamic tests (4.2)-(4.7) of Systems 2 and 3 carry two known model differences:
  (4.7) starts each valid period from r = 0 with the input filter's state F b = b(t0),
  while F b of the true history lags b by tau_in b'; the residual keeps alpha tau_in of
  that lag, and decays with alpha = 0.1 1/s. After the engagement the engine torque
  ramps through its 0.1 s request filter, so b' reaches 10^3 N m/s times u / eta in the
  low gears: up to 50 N m while u > 2.5 (gears 1-7), 15 N m above. T4 adds the switching
  between the four roots of (4.8), whose filtered residuals differ by their different
  starts: 200 N m. T7 reads I_batt as C_batt dSoC_est/dt through a 0.5 s filter, whose
  lag of 0.5 s x dI_batt/dt (up to 300 A/s) gives T_em errors of k_i 150 A U_b/U_f:
  4000 N m. These bounds catch a sign or a 10 % error, not a 1 % one.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from bench.loop import decoded_ticks
from ecu_diag.calibration import load_calibration
from ecu_diag.core.library import diagnoser
from ecu_diag.systems import create
from plant_sim.scenario import build
from plant_sim.sensors import load_sensor_specs

pytestmark = [pytest.mark.filterwarnings("ignore::RuntimeWarning"),
              pytest.mark.slow]      # drives whole cycles (make check leaves it out)

CAL = load_calibration()
RATIOS = [0.0] + CAL["model"]["ratios"]          # u by gear index (0: no gear)
SOC_SLOPE = 32 * 9.0                             # V per unit SoC, n max|dU_oc/dSoC|


def _dynamic(low: float, high: float):
    return lambda u, e: low if u > 2.5 else high


def tolerance(system: int, test: str, u: float, soc_err: float) -> float:
    static = {
        (1, "T1"): lambda u, e: 0.02,
        (2, "T1"): lambda u, e: 0.02,
        (3, "T1"): lambda u, e: 0.01,
        (1, "T2"): lambda u, e: 0.069 + 0.0393 * u,
        (1, "T3"): lambda u, e: 0.053 + 0.0171 * u + 1.5 * SOC_SLOPE * e,
        (2, "T2"): lambda u, e: 0.053 + 0.0171 * u + 1.5 * SOC_SLOPE * e,
        (1, "T4"): lambda u, e: 13.7,
        (2, "T5"): lambda u, e: 0.015 + 0.009 * u,
        (3, "T2"): lambda u, e: 0.012 + 0.0043 * u + SOC_SLOPE * e,
        (2, "T3"): _dynamic(50.0, 15.0), (2, "T4"): _dynamic(50.0, 15.0),
        (3, "T3"): _dynamic(50.0, 15.0), (3, "T5"): _dynamic(50.0, 15.0),
        (3, "T6"): _dynamic(50.0, 15.0),
        (3, "T4"): lambda u, e: 200.0, (3, "T7"): lambda u, e: 4000.0,
    }
    return static[(system, test)](u, soc_err)


@pytest.fixture(scope="module")
def drive():
    """One noise-free FTP75 through the frame path: decoded ticks, and the largest
    |SoC_est - SoC| of the plant."""
    zero = {s: {"additive_power": 0.0, "proportional_power": 0.0} for s in load_sensor_specs()[1]}
    com, ticks, run = decoded_ticks(build("noise-free", {"cycle": "ftp75", "seed": 1, "noise": zero}))
    return com, ticks, float(np.abs(run["SoC_est"] - run["SoC"]).max())


def _run(com, ticks, system: int, cal: dict, core: str = "python"):
    d = diagnoser(system, cal, core) or create(system, cal, com.signal_bit,
                                               cal["com"]["tick_period"])
    state = d.init_state()
    r, valid, gear = [], [], []
    for t in ticks:
        out = d.step(state, t.values, t.usable)      # the messages not timed out, as a mask
        r.append([x.r for x in out.tests])
        valid.append([x.valid for x in out.tests])
        gear.append(out.gear)
    return d.test_names, np.array(r), np.array(valid, dtype=bool), np.array(gear)


def _excess(com, ticks, soc_err, system, cal, core: str = "python") -> list[str]:
    """Each (test, gear) whose largest valid |r| exceeds its tolerance, with the figures."""
    names, r, valid, gear = _run(com, ticks, system, cal, core)
    out = []
    for k, test in enumerate(names):
        for g in np.unique(gear[valid[:, k]]):
            worst = float(np.abs(r[valid[:, k] & (gear == g), k]).max())
            tol = tolerance(system, test, RATIOS[g], soc_err)
            if worst > tol:
                out.append(f"{test} gear {g}: |r| {worst:.4g} > {tol:.4g}")
    return out


def test_the_run_covers_every_gear_and_soc_est_follows_the_soc(drive):
    com, ticks, soc_err = drive
    gears = {int(round(t.values["gear"])) for t in ticks}
    assert gears == set(range(13))
    assert soc_err < 1e-3


@pytest.mark.parametrize("core", ["python", "c", "c-float"])
@pytest.mark.parametrize("system", [1, 2, 3])
def test_every_valid_residual_stays_within_its_physical_tolerance_without_noise(drive, system, core):
    com, ticks, soc_err = drive
    names, r, valid, _ = _run(com, ticks, system, CAL, core)
    assert valid.any(axis=0).all(), "every test is valid somewhere on FTP75"
    assert _excess(com, ticks, soc_err, system, CAL, core) == []


@pytest.mark.parametrize("system, key, factor", [
    (1, "k_i", 1.02), (1, "R_em", 1.05), (2, "R_em", 1.05), (3, "R_em", 1.05),
    (2, "u_em", 1.05), (3, "u_em", 1.05)])
def test_an_ecu_model_a_few_percent_off_breaks_a_tolerance(drive, system, key, factor):
    com, ticks, soc_err = drive
    cal = copy.deepcopy(CAL)
    cal["model"][key] *= factor
    assert _excess(com, ticks, soc_err, system, cal)
