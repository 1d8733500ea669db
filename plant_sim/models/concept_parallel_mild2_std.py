"""concept_parallel_mild2_std (spec 2.1.2, 3.1): the vehicle's wiring and its solver.

Engine and flywheel -- clutch -- mechanical join with the EM -- gearbox -- final
gear -- wheels; battery on the EM's DC side. The continuous states (speeds, U_filt,
SoC, battery temperature, fuel) are integrated here with fixed explicit steps; the
component models only give equations. Mechanical degrees of freedom depend on the
mode: the wheel speed w_w always, the engine side w_ice while the clutch slips or is
open, and the free input shaft w_mj in neutral. Mode changes conserve angular
momentum (clutch lock, synchroniser at a gear change) and book the kinetic energy
they destroy as clutch or synchroniser loss, so the energy balance can be checked.

The solver is compiled with the models bound to the family names of ``MODELS``, one
per family (plant_sim.vehicle compiles it again for another choice); ``V`` is the tuple
of their parameter records in that order, ``X`` the state records of the engine and the
EM, ``S`` the vehicle's state record.
"""

from __future__ import annotations

from plant_sim import models
from plant_sim.models import (buffer_simple2 as buffer, chassis_simple4 as chassis,
                              clutch_simple1 as clutch,
                              controller_parallel_mild2 as controller,
                              electricmotor_quasistatic2 as em,
                              engine_scalable1 as engine, fueltank_simple1 as fueltank,
                              gearbox_manual1 as gearbox, mechanicaljoin_gear1 as mj)
from plant_sim.models.base import Params, contactor_opens, kernel, record

# family: the name its model is bound to here, in the order of V; then the controller
MODELS = {"engine": "engine", "fueltank": "fueltank", "clutch": "clutch",
          "mechanicaljoin": "mj", "gearbox": "gearbox", "chassis": "chassis",
          "buffer": "buffer", "electricmotor": "em", "controller": "controller"}
PLANT = tuple(MODELS)[:-1]          # the families of V; X: the engine's and the EM's
# concept_parallel_mild1_std compiles this solver again with the EM joined to the engine,
# before the clutch (2.1.1)
NAME = "concept_parallel_mild2_std"
EM_BEFORE_CLUTCH = False

ENERGY_TERMS = ("fuel", "chem", "ice_shaft", "em_shaft", "dc", "engine_loss",
                "battery_loss", "clutch_loss", "sync_loss", "gearbox_loss",
                "brake_loss", "roll_loss", "drag_loss", "slope_work")
(FUEL, CHEM, ICE_SHAFT, EM_SHAFT, DC, ENGINE_LOSS, BATTERY_LOSS, CLUTCH_LOSS, SYNC_LOSS,
 GEARBOX_LOSS, BRAKE_LOSS, ROLL_LOSS, DRAG_LOSS, SLOPE_WORK) = range(len(ENERGY_TERMS))


class Vehicle:
    """The concept's models (``models.base.Model``, by family) and its state record."""

    def __init__(self, p: dict[str, Params]):
        for family in MODELS:
            models.require(family, globals()[MODELS[family]], p[family]["model"], NAME)
        for family in PLANT:
            setattr(self, "em" if family == "electricmotor" else family,
                    models.create(family, p[family]["model"], p[family]))
        self.V = tuple(getattr(self, "em" if f == "electricmotor" else f).P for f in PLANT)
        eng, E = self.engine, self.em
        w0 = eng.w_idle     # the engine idles, the input shaft turns with it
        eng.S = engine.state(p["engine"], w0)
        E.S = em.state(p["electricmotor"], mj.w_em(self.mechanicaljoin.P, w0))
        self.X = (eng.S, E.S)
        # at rest in neutral, the engine idling with the clutch engaged
        self.S = record({
            "w_w": 0.0,                     # wheel speed [rad/s]
            "w_mj": eng.w_idle,             # input shaft in neutral [rad/s]
            "w_ice": eng.w_idle,            # engine side of the clutch [rad/s]
            "locked": True,                 # clutch locked (engine side moves with w_mj)
            "slip_sign": 1.0,               # slip direction when an overload breaks the lock
            "soc": self.buffer.SoC_init,
            "contactor": True,              # the pack's contactor closed (contactor_opens)
            "T_batt": float(p["environment"]["T_amb"]),
            "m_fuel": self.fueltank.m_fuel_init,
            "distance": 0.0,
            # inputs held over a tick
            "gear": 0, "ctrl": 1.0, "ice_controller": 0.0, "U_em": 0.0,
            "T_brake_control": 0.0, "slope": 0.0,
            "rho_air": 0.0, "T_amb": float(p["environment"]["T_amb"]),
            # outputs of the tick's first sub-step
            "T_ice": 0.0, "T_clutch": 0.0, "T_brake": 0.0, "fuel_rate": 0.0,
            "T_gen": 0.0,                   # no generator
            "a": 0.0,                       # vehicle acceleration dv/dt [m/s^2]
            "energy": [0.0] * len(ENERGY_TERMS)})

    def controller(self, p: Params) -> models.Model:
        """The energy management, with its copy of the driveline's ratios."""
        return models.create("controller", p["model"], p,
                             ratios=self.gearbox.ratios.tolist(), u_final=self.chassis.u_final,
                             u_em=self.mechanicaljoin.u_em, em_before_clutch=EM_BEFORE_CLUTCH)

    @property
    def energy(self) -> dict[str, float]:
        return dict(zip(ENERGY_TERMS, self.S["energy"].tolist()))

    def kinetic_energy(self) -> float:
        return kinetic_energy(self.V, self.S)


def top_speed_mps(p: dict[str, Params]) -> float:
    """The speed above which neither machine can turn the wheels, in top gear: the
    gearbox input at the faster of the engine's governor speed (where its full-load curve
    ends) and the EM's no-load speed at the full pack's open-circuit voltage (its local
    controller limits U_em to the battery voltage), v = w / (u_gb,min u_final) r_w.
    In a parallel hybrid the EM can turn the shaft past the governor (dragging the engine,
    or with the clutch open), so the faster machine bounds the vehicle."""
    eng, E, bat = (models.create(f, p[f]["model"], p[f])
                   for f in ("engine", "electricmotor", "buffer"))
    w_em = E.no_load_speed(bat.U_max) / p["mechanicaljoin"]["u_em"]
    u_total = min(p["gearbox"]["ratios"]) * p["chassis"]["u_final"]
    return max(eng.w_max, w_em) / u_total * p["chassis"]["r_w"]


# -- kinematics -----------------------------------------------------------------------
@kernel
def total_ratio(V, gear):
    eng, ft, cl, mj_, gb, ch, bat, E = V
    return gearbox.ratio(gb, gear) * ch.u_final


@kernel
def mass(V, S):
    eng, ft, cl, mj_, gb, ch, bat, E = V
    return ch.m_init - (ft.m_fuel_init - S.m_fuel)


@kernel
def w_mj_of(V, S):
    return total_ratio(V, S.gear) * S.w_w if S.gear else S.w_mj


@kernel
def inertias(V, gear):
    """(J_e, J_m) [kg m^2]: the engine side of the clutch (engine, flywheel) and the
    gearbox input side; the EM's J_em u_em^2 (2.12) on the side it is joined to."""
    eng, ft, cl, mj_, gb, ch, bat, E = V
    J_em = E.J * (mj_.u_em * mj_.u_em)
    if EM_BEFORE_CLUTCH:
        return eng.J + cl.J + J_em, gearbox.inertia(gb, gear)
    return eng.J + cl.J, gearbox.inertia(gb, gear) + J_em


@kernel
def w_em_of(V, w_mj, w_ice):
    """The EM's speed, from the shaft it is joined to."""
    eng, ft, cl, mj_, gb, ch, bat, E = V
    return mj.w_em(mj_, w_ice if EM_BEFORE_CLUTCH else w_mj)


@kernel
def electrics(V, X, S, w_em):
    """(T_em, I_em, I_batt, U_batt, chemical power) at the state's EM voltage and SoC;
    with the contactor open the EM has no DC link and carries no current (control
    holds its terminals at its back-EMF)."""
    eng, ft, cl, mj_, gb, ch, bat, E = V
    X_em = X[1]
    if not S.contactor:
        return 0.0, 0.0, 0.0, buffer.open_circuit_voltage(bat, S.soc, S.T_batt), 0.0
    T_em = em.torque(E, X_em, S.U_em, w_em)
    I_em = em.current(E, X_em, T_em)
    E_oc = buffer.open_circuit_voltage(bat, S.soc, S.T_batt)
    R = buffer.resistance(bat, S.soc, S.T_batt)
    I_b = em.battery_current(E, X_em, I_em, S.U_em, E_oc, R)
    if I_b < 0.0:                       # charging: the buffer's slope for that direction
        I_b = em.battery_current(E, X_em, I_em, S.U_em, E_oc,
                                 buffer.charge_resistance(bat, S.soc, S.T_batt))
    U_b = buffer.terminal_voltage(bat, S.soc, S.T_batt, I_b)
    return (T_em, I_em, I_b, (U_b if U_b > 0.0 else 0.0),          # U_batt = max{0, .}
            buffer.chemical_power(bat, S.soc, S.T_batt, I_b))


@kernel
def sense(V, X, S):
    """True signals that depend on the state only, at the start of a tick:
    (w_ice, w_em, w_gb, w_w, v, T_em, I_em, I_batt, U_batt)."""
    eng, ft, cl, mj_, gb, ch, bat, E = V
    w_mj = w_mj_of(V, S)
    w_ice = w_mj if S.locked else S.w_ice
    w_em = w_em_of(V, w_mj, w_ice)
    T_em, I_em, I_b, U_b, _ = electrics(V, X, S, w_em)
    return (w_ice, w_em, S.w_w * ch.u_final, S.w_w,
            S.w_w * ch.r_w, T_em, I_em, I_b, U_b)


@kernel
def before_step(V, X, S):
    """State signals of a tick, read before it is integrated:
    (SoC, T_batt, U_filt, fuel used, distance, clutch locked)."""
    eng, ft, cl, mj_, gb, ch, bat, E = V
    return (S.soc, S.T_batt, em.voltage(E, X[1], S.U_em), ft.m_fuel_init - S.m_fuel,
            S.distance, float(S.locked))


@kernel
def kinetic_energy(V, S):
    eng, ft, cl, mj_, gb, ch, bat, E = V
    J_e, J_m = inertias(V, S.gear)
    w_mj = w_mj_of(V, S)
    w_ice = w_mj if S.locked else S.w_ice
    return 0.5 * (mass(V, S) * (ch.r_w * ch.r_w) * (S.w_w * S.w_w) + J_m * (w_mj * w_mj)
                  + J_e * (w_ice * w_ice))


# -- inputs of a tick -----------------------------------------------------------------
@kernel
def control(V, X, S, ctl, soc_est, dt, acc, brake, gear, clutch, w_ice_s, w_em_s, U_batt_s,
            I_batt_s, slope, rho_air, T_amb):
    """The controllers of one tick on the measured signals: energy management (3.11),
    the local controllers and the battery controller's SoC estimate; their commands are
    held over the tick. Returns (T_demand, T_ice_req, T_em_req, T_brake_control,
    ice_controller, U_em_control, U_em)."""
    eng, ft, cl, mj_, gb, ch, bat, E = V
    T_demand, T_ice_req, T_em_req, T_brake_control = controller.step(
        ctl[0], ctl[1], engine.full_load_torque(eng, w_ice_s), dt, acc, brake, gear,
        clutch, w_ice_s, soc_est.soc_est)
    ice_controller = engine.local_controller(eng, T_ice_req, w_ice_s)
    U_ctrl = em.local_controller(E, T_em_req, w_em_s, U_batt_s)
    U_em = em.power_electronics(E, U_ctrl)
    if not S.contactor:               # no DC link: the terminals show the back-EMF
        w_mj = w_mj_of(V, S)
        U_em = em.back_emf(E, w_em_of(V, w_mj, w_mj if S.locked else S.w_ice))
    soc_est.soc_est = buffer.local_controller(bat, soc_est.soc_est, I_batt_s, dt)
    set_inputs(V, S, gear, clutch, ice_controller, U_em, T_brake_control, slope, rho_air,
               T_amb)
    return T_demand, T_ice_req, T_em_req, T_brake_control, ice_controller, U_ctrl, U_em


@kernel
def set_inputs(V, S, gear, ctrl, ice_controller, U_em, T_brake_control, slope, rho_air,
               T_amb):
    if ctrl <= 0.0 and S.locked:
        unlock(V, S, 0.0)
    if gear != S.gear:
        change_gear(V, S, gear)
    S.ctrl = ctrl
    S.ice_controller, S.U_em, S.T_brake_control = ice_controller, U_em, T_brake_control
    S.slope, S.rho_air, S.T_amb = slope, rho_air, T_amb


@kernel
def unlock(V, S, T_carried):
    S.w_ice = w_mj_of(V, S)
    S.locked = False
    S.slip_sign = 1.0 if T_carried >= 0.0 else -1.0


@kernel
def change_gear(V, S, gear):
    """Synchroniser: the input shaft takes the new ratio's speed, momentum kept."""
    eng, ft, cl, mj_, gb, ch, bat, E = V
    ke0 = kinetic_energy(V, S)
    w_mj = w_mj_of(V, S)
    J_e, J_m = inertias(V, S.gear)
    if S.locked:
        J_m += J_e
    J_v = mass(V, S) * (ch.r_w * ch.r_w)
    S.gear = gear
    if gear:
        Gr = total_ratio(V, gear)
        S.w_w = (J_v * S.w_w + Gr * J_m * w_mj) / (J_v + Gr * Gr * J_m)
    else:
        S.w_mj = w_mj
    S.energy[SYNC_LOSS] += ke0 - kinetic_energy(V, S)


# -- solver ---------------------------------------------------------------------------
@kernel
def advance(V, X, S, dt, substeps):
    """Integrate the plant over one tick with ``substeps`` explicit steps."""
    eng, ft, cl, mj_, gb, ch, bat, E = V
    X_ice, X_em = X
    h = dt / substeps
    gear, ctrl, ic = S.gear, S.ctrl, S.ice_controller
    u_f, r_w = ch.u_final, ch.r_w
    Gr = gearbox.ratio(gb, gear) * u_f
    J_e, J_m = inertias(V, gear)
    En = S.energy
    unlock_now = False
    dw_ice = 0.0
    for k in range(substeps):
        m = mass(V, S)
        w_w = S.w_w
        w_mj = Gr * w_w if gear else S.w_mj
        locked = S.locked
        w_ice = w_mj if locked else S.w_ice
        w_em = w_em_of(V, w_mj, w_ice)
        T_em, I_em, I_b, U_b, P_chem = electrics(V, X, S, w_em)
        if S.contactor and contactor_opens(bat, S.soc, I_b):
            S.contactor = False                                     # the BMS's trip
            T_em, I_em, I_b, U_b, P_chem = electrics(V, X, S, w_em)
        T_ice = engine.torque(eng, X_ice, ic, w_ice)
        mdot = engine.fuel_rate(eng, X_ice, ic, w_ice)
        # torque on the clutch's engine side, and at the gearbox input (2.12)
        T_e = mj.torque(mj_, T_em, T_ice) if EM_BEFORE_CLUTCH else T_ice
        if locked:
            T_c = T_e
        else:
            dw = w_ice - w_mj
            T_c = clutch.slip_torque(cl, ctrl, dw if dw != 0.0 else S.slip_sign)
        T_mj = T_c if EM_BEFORE_CLUTCH else mj.torque(mj_, T_em, T_c)
        T_loss = gearbox.loss_torque(gb, gear, w_mj)
        T_drag, T_roll, T_slope = chassis.resistance(ch, w_w, m, S.slope, S.rho_air)
        T_br = chassis.brake_torque(ch, S.T_brake_control, w_w)
        J_side = J_m + (J_e if locked else 0.0)
        if gear:
            T_gb = gearbox.output_torque(gb, gear, T_mj, T_loss)
            dw_w = (T_gb * u_f - T_drag - T_br - T_roll - T_slope) \
                / (m * r_w * r_w + J_side * Gr * Gr)            # (3.12.3) chassis
            dw_mj = Gr * dw_w
            P_gb = T_mj * w_mj - T_gb * u_f * w_w
        else:
            dw_w = (-T_drag - T_br - T_roll - T_slope) / (m * r_w * r_w)
            dw_mj = (T_mj - T_loss) / J_side
            P_gb = T_loss * w_mj
        if locked:
            T_c = T_e - J_e * dw_mj          # torque the locked clutch carries
            unlock_now = abs(T_c) > clutch.capacity(cl, ctrl)
        else:
            dw_ice = (T_e - T_c) / J_e
            En[CLUTCH_LOSS] += h * T_c * (w_ice - w_mj)
        if k == 0:
            S.T_ice, S.T_clutch, S.T_brake, S.fuel_rate = T_ice, T_c, T_br, mdot
            S.a = dw_w * r_w
        # energy flows over the step
        En[FUEL] += h * mdot * eng.H
        En[CHEM] += h * P_chem
        En[ICE_SHAFT] += h * T_ice * w_ice
        En[EM_SHAFT] += h * T_em * w_em
        En[DC] += h * U_b * I_b
        En[ENGINE_LOSS] += h * engine.loss_power(eng, X_ice, ic, w_ice)
        En[BATTERY_LOSS] += h * (P_chem - U_b * I_b)
        En[GEARBOX_LOSS] += h * P_gb
        En[BRAKE_LOSS] += h * T_br * w_w
        En[ROLL_LOSS] += h * T_roll * w_w
        En[DRAG_LOSS] += h * T_drag * w_w
        En[SLOPE_WORK] += h * T_slope * w_w
        # explicit step of the states
        S.w_w = w_w + h * dw_w
        S.distance += h * w_w * r_w
        if not gear:
            S.w_mj = w_mj + h * dw_mj
        engine.step(eng, X_ice, h, ic, w_ice)
        em.step(E, X_em, h, S.U_em, w_em)
        soc, T_batt = S.soc, S.T_batt
        S.soc += h * buffer.d_soc(bat, soc, T_batt, I_b)
        S.T_batt += h * buffer.d_temperature(bat, soc, T_batt, I_b, S.T_amb)
        S.m_fuel += h * fueltank.d_mass(ft, mdot)
        if locked:
            if unlock_now:
                unlock(V, S, T_c)
        else:
            S.w_ice = max(0.0, w_ice + h * dw_ice)
            if ctrl > 0.0:
                maybe_lock(V, S, w_ice - w_mj, J_e, J_m, Gr, m * r_w * r_w)


@kernel
def maybe_lock(V, S, dw_before, J_e, J_m, Gr, J_v):
    eng, ft, cl, mj_, gb, ch, bat, E = V
    w_mj = w_mj_of(V, S)
    dw = S.w_ice - w_mj
    crossed = (dw > 0.0) != (dw_before > 0.0) and dw_before != 0.0
    closing = abs(dw) < cl.slip_speed and abs(dw) < abs(dw_before)
    if not (crossed or closing):     # an overloaded clutch keeps slipping
        return
    ke0 = kinetic_energy(V, S)
    J_d = J_m + (J_v / (Gr * Gr) if S.gear else 0.0)    # driveline at the join
    w = (J_e * S.w_ice + J_d * w_mj) / (J_e + J_d)        # momentum kept
    if S.gear:
        S.w_w = w / Gr
    else:
        S.w_mj = w
    S.locked = True
    S.energy[CLUTCH_LOSS] += ke0 - kinetic_energy(V, S)
