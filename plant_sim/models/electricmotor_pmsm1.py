"""electricmotor_pmsm1 (spec 2.6.4): a three-phase permanent-magnet synchronous machine
and its inverter, as a dq model in the rotor reference frame with the Park
transformation; field-oriented i_d = 0 control; sized as the truck's machine (spec 3.5).

The spec names the model, says the Park transformation is used and refers the equations
to the CAPSim documentation [1], which it does not include. They are therefore the
standard rotor-frame model of Pillay & Krishnan, "Modeling, simulation, and analysis of
permanent-magnet motor drives, Part I: the permanent-magnet synchronous motor drive",
IEEE Trans. Ind. Appl. 25(2), 1989, pp. 265-273, and of Krause, Wasynczuk, Sudhoff,
Pekarek, "Analysis of Electric Machinery and Drive Systems", 3rd ed., Wiley 2013, ch. 3
(reference-frame theory) and ch. 4 (permanent-magnet ac machines). The d axis lies on
the magnet axis at the electrical angle theta_e = p theta, the q axis 90 deg ahead; the
transformation is amplitude-invariant (factor 2/3), so i_d, i_q are phase amplitudes
and powers carry the factor 3/2:

    L_d di_d/dt = v_d - R_s i_d + w_e L_q i_q                        w_e = p w
    L_q di_q/dt = v_q - R_s i_q - w_e L_d i_d - w_e psi_m
    T   = 3/2 p (psi_m i_q + (L_d - L_q) i_d i_q)
    P_el = 3/2 (v_d i_d + v_q i_q)

The family carries one voltage from the controller to the machine; here it is v_q.
- local_controller: i_d = 0 (maximum torque per ampere of the default surface-magnet
  machine, L_d = L_q). T_req is held to T_max and to P_max / |w| (no power limit below
  ``w_guard``, which guards that division); i_q* = T / (3/2 p psi_m); v_q = R_s i_q* +
  w_e psi_m, the dq steady state with i_d = 0. The DC link limits the voltage vector to
  U_max = U_batt,sens / sqrt(3) (space-vector PWM, linear range). In that steady state
  |v|^2 = (R_s i_q + w_e psi_m)^2 + (w_e L_q i_q)^2, so i_q* is held to the interval
  where |v| <= U_max, the roots of (R_s^2 + w_e^2 L_q^2) i^2 + 2 R_s w_e psi_m i
  + (w_e psi_m)^2 - U_max^2 = 0: the machine then settles on the voltage circle, not
  beyond it. With no real root (back-EMF beyond the link: above the no-load speed) the
  controller takes the vertex i = -R_s w_e psi_m / (R_s^2 + w_e^2 L_q^2), the least
  voltage vector. It has its own calibration (psi_m, R_s, L_q), equal to the healthy
  machine's: faults change the machine, not the controller's copy.
- power_electronics: U = k_pe U_control (fault f_pe, spec 4.2), v_q = U.
- the inverter holds i_d near 0 with the decoupling voltage v_d = -w_e L_q i_q, computed
  inside the model from the state i_q and the speed the machine turns at. Its current
  loop runs much faster than the vehicle step, so v_d is continuous state feedback:
  then L_d di_d/dt = -R_s i_d (i_d decays to 0) and i_q settles at (v_q - w_e psi_m)/R_s.
  There is no field weakening: above the no-load speed U_max / (p psi_m) the torque is
  not controllable.
- step: the current equations are linear in (i_d, i_q) for the step's constant U and w,
  and with the decoupling lower triangular, A = [[-R_s/L_d, 0], [-w_e L_d/L_q,
  -R_s/L_q]]: step uses their exact solution over h (the matrix exponential of A,
  written out), not an Euler step. Why: the truck allows steps up to 1/80 s (one
  substep), longer than L/R (10 ms here; a few ms in other machines), where Euler
  oscillates or diverges; and without the decoupling the eigenvalues -R_s/L +- j w_e
  make Euler unstable at any vehicle step (h w_e = 1.8 at 290 rad/s and h = 1/640 s).
  The solution is exact for any h at the cost of two exponentials. The electrical angle
  advances exactly as well, theta_e += w_e h.
- torque, current, voltage and battery_current read the state X. voltage() and
  battery_current() take no speed: X keeps the electrical speed of the last step,
  ``w_e``, for the inverter's v_d. current() is the phase-current amplitude
  sqrt(i_d^2 + i_q^2) with the sign of i_q; battery_current takes the power from the dq
  currents and voltages (the amplitude I it is passed has no phase) and solves the DC
  source E_oc - R_batt I: R I^2 - E_oc I + P_el = 0, the root near P_el / E_oc, as
  electricmotor_quasistatic2 does. The inverter is lossless. There is no 300 A clip
  (that is quasistatic2's non-physical behaviour, spec 2.6.2); the controller's P_max
  keeps the DC current below it for the truck's pack.

The machine is voltage-fed (the family interface gives the controller no current): a
speed change Dw between controller updates, or a speed-sensor error, moves the steady
current by p psi_m Dw / R_s (22.5 A, 15 N m per rad/s with the truck's values), the
lag L/R smoothing it.
"""

from __future__ import annotations

import math

import numpy as np

from plant_sim.models.base import Params, dc_current, kernel, record

FAMILY = "electricmotor"
TWO_PI_3 = 2.0 * math.pi / 3.0
TWO_PI = 2.0 * math.pi
INV_SQRT3 = 1.0 / math.sqrt(3.0)      # SVPWM: phase-voltage amplitude <= U_dc / sqrt(3)


def parameters(p: Params) -> np.record:
    n_p, psi = float(p["pole_pairs"]), float(p["psi_m"])
    L_d, L_q, R = float(p["L_d"]), float(p["L_q"]), float(p["R_s"])
    if not (n_p > 0 and psi > 0 and L_d > 0 and L_q > 0 and R > 0):
        raise ValueError("electricmotor_pmsm1: pole_pairs, psi_m, L_d, L_q, R_s must be > 0")
    return record({"n_p": n_p, "psi_m": psi, "L_d": L_d, "L_q": L_q, "R_s": R,
                   # the local controller's calibration: the healthy machine
                   "psi_m_c": psi, "R_s_c": R, "L_q_c": L_q,
                   "T_max": float(p["T_max"]), "P_max": float(p["P_max"]),
                   "w_guard": float(p["w_guard"]), "U_min": float(p["U_batt_min"]),
                   "J": float(p["J_em"]), "k_pe": float(p["k_pe"])})


def state(p: Params, w0: float = 0.0) -> np.record:
    """Currents at rest, angle 0; ``w_e`` the electrical speed at the initial speed w0."""
    return record({"i_d": 0.0, "i_q": 0.0, "theta_e": 0.0,
                   "w_e": float(p["pole_pairs"]) * float(w0)})


# -- Park transformation (amplitude-invariant, d axis at theta) ----------------------
@kernel
def park(theta, a, b, c):
    """abc -> (d, q): d = 2/3 sum x_k cos(theta_k), q = -2/3 sum x_k sin(theta_k),
    theta_k = theta, theta - 2 pi/3, theta + 2 pi/3. The balanced set
    x_k = X cos(theta_k + phi) gives d = X cos(phi), q = X sin(phi)."""
    d = (a * math.cos(theta) + b * math.cos(theta - TWO_PI_3)
         + c * math.cos(theta + TWO_PI_3)) * (2.0 / 3.0)
    q = -(a * math.sin(theta) + b * math.sin(theta - TWO_PI_3)
          + c * math.sin(theta + TWO_PI_3)) * (2.0 / 3.0)
    return d, q


@kernel
def inverse_park(theta, d, q):
    """(d, q) -> abc: x_k = d cos(theta_k) - q sin(theta_k) (zero sequence 0: a star
    winding without neutral)."""
    a = d * math.cos(theta) - q * math.sin(theta)
    b = d * math.cos(theta - TWO_PI_3) - q * math.sin(theta - TWO_PI_3)
    c = d * math.cos(theta + TWO_PI_3) - q * math.sin(theta + TWO_PI_3)
    return a, b, c


@kernel
def phase_currents(P, X):
    """(i_a, i_b, i_c) [A] of the state at its electrical angle."""
    return inverse_park(X.theta_e, X.i_d, X.i_q)


# -- controller and inverter ------------------------------------------------------------
@kernel
def torque_constant(P):
    """3/2 p psi_m [N m/A] of the controller's calibration (T per A of i_q at i_d = 0)."""
    return 1.5 * P.n_p * P.psi_m_c


@kernel
def local_controller(P, T_req, w_sens, U_batt_sens):
    """U_control = v_q [V] for T_req at i_d = 0, within T_max, P_max and the DC link."""
    aw = abs(w_sens)
    T_lim = P.T_max
    if aw > P.w_guard:                  # P_max / |w|; below w_guard the torque limit only
        T_lim = min(T_lim, P.P_max / aw)
    T = T_req if abs(T_req) <= T_lim else math.copysign(T_lim, T_req)
    i_q = T / torque_constant(P)        # T = 3/2 p psi_m i_q at i_d = 0
    w_e = P.n_p * w_sens
    R, E, Xs = P.R_s_c, w_e * P.psi_m_c, w_e * P.L_q_c     # v_q = R i + E, v_d = -Xs i
    U_max = max(U_batt_sens, 0.0) * INV_SQRT3              # SVPWM linear range
    # (R i + E)^2 + (Xs i)^2 <= U_max^2: a i^2 + 2 R E i + E^2 - U_max^2 <= 0, whose
    # discriminant / 4 is a U_max^2 - Xs^2 E^2 (a > 0 since R > 0)
    a = R * R + Xs * Xs
    disc = a * U_max * U_max - Xs * Xs * E * E
    if disc < 0.0:                      # beyond the link's reach: the least |v|
        i_q = -R * E / a
    else:
        root = math.sqrt(disc)
        i_lo, i_hi = (-R * E - root) / a, (-R * E + root) / a
        i_q = i_lo if i_q < i_lo else (i_hi if i_q > i_hi else i_q)
    return R * i_q + E                  # q-axis steady state with i_d = 0


@kernel
def power_electronics(P, U_control):
    """v_q applied to the machine [V]."""
    return P.k_pe * U_control           # fault f_pe: k_pe != 1 (spec 4.2)


@kernel
def d_axis_voltage(P, X):
    """v_d = -w_e L_q i_q [V], the inverter's decoupling at the state."""
    return -X.w_e * P.L_q * X.i_q


# -- machine ------------------------------------------------------------------------------
@kernel
def torque(P, X, U, w):
    """T [N m] of the state's currents (U and w act through the currents)."""
    return 1.5 * P.n_p * (P.psi_m * X.i_q + (P.L_d - P.L_q) * X.i_d * X.i_q)


@kernel
def current(P, X, T):
    """Phase-current amplitude sqrt(i_d^2 + i_q^2) [A], with the sign of i_q."""
    I = math.sqrt(X.i_d * X.i_d + X.i_q * X.i_q)
    return I if X.i_q >= 0.0 else -I


@kernel
def voltage(P, X, U):
    """Phase-voltage amplitude sqrt(v_d^2 + v_q^2) [V], v_q = U."""
    v_d = d_axis_voltage(P, X)
    return math.sqrt(v_d * v_d + U * U)


@kernel
def electrical_power(P, X, U):
    """3/2 (v_d i_d + v_q i_q) [W] into the machine (amplitude-invariant dq)."""
    return 1.5 * (d_axis_voltage(P, X) * X.i_d + U * X.i_q)


@kernel
def battery_current(P, X, I, U, E_oc, R_batt):
    """DC current [A] drawn from E_oc - R_batt I_batt by the machine's power (lossless
    inverter); I, the amplitude, is not needed: the dq state gives the power."""
    return dc_current(electrical_power(P, X, U), E_oc, R_batt, P.U_min)


@kernel
def back_emf(P, w):
    """The voltage U [V] at which the machine carries no current at speed w [rad/s]:
    what its terminals show with the DC link open."""
    return P.n_p * P.psi_m * w          # i_q at rest, i_d = 0: v_q = w_e psi_m


@kernel
def no_load_speed(P, U_dc):
    """Speed [rad/s] where the back-EMF amplitude p psi_m w reaches U_dc / sqrt(3)."""
    return max(U_dc, 0.0) * INV_SQRT3 / (P.n_p * P.psi_m)


@kernel
def _lag_difference(a, b, h):
    """(e^{-a h} - e^{-b h}) / (b - a), and h e^{-a h} as b -> a (no cancellation)."""
    x = (b - a) * h
    g = -math.expm1(-x) / x if abs(x) > 1e-12 else 1.0 - 0.5 * x
    return math.exp(-a * h) * h * g


@kernel
def step(P, X, h, U, w):
    """Advance (i_d, i_q, theta_e) over h [s] with v_q = U and w constant: the exact
    solution of the dq equations with v_d = -w_e L_q i_q (see the module docstring)."""
    w_e = P.n_p * w
    a = P.R_s / P.L_d                   # d axis: di_d/dt = -a i_d
    b = P.R_s / P.L_q                   # q axis: di_q/dt = -c i_d - b i_q + u
    c = w_e * P.L_d / P.L_q
    i_q_ss = (U - w_e * P.psi_m) / P.R_s            # u / b, the steady state at i_d = 0
    i_d0, i_q0 = X.i_d, X.i_q
    # x(h) = e^{Ah} x0 + (I - e^{Ah}) x_ss, e^{Ah} = [[e^{-ah}, 0], [-c f, e^{-bh}]],
    # f = (e^{-ah} - e^{-bh}) / (b - a); x_ss = (0, i_q_ss)
    e_a = math.exp(-a * h)
    e_b = math.exp(-b * h)
    f = _lag_difference(a, b, h)
    X.i_d = e_a * i_d0
    X.i_q = i_q_ss + (i_q0 - i_q_ss) * e_b - c * f * i_d0
    th = X.theta_e + w_e * h
    X.theta_e = th - TWO_PI * math.floor(th / TWO_PI)
    X.w_e = w_e
