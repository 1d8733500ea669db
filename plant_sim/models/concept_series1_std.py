"""concept_series1_std (spec 2.1.3): the series hybrid's wiring and its solver.

Engine -- inertia (shaft) -- generator; generator and EM on the electric split with the
buffer; EM -- final gear -- wheels. The genset shaft's speed w_ice follows from the
engine's and the generator's torques on the summed inertia (inertia_simple1, 2.8); the
vehicle's from the EM's torque through the final gear, with the EM rotor's inertia
J_em u_final^2 added to the vehicle's ("the inertias are summed", 2.1). There is no
clutch and no gearbox: the EM shaft is the final gear's input, and the driver's single
"gear" (1 when moving, 0 at rest) only says whether the EM is asked to drive.

The split (2.13) adds the machines' DC currents. The buffer's terminal voltage depends
on their sum, so the split adds them as drawn from an ideal source at the buffer's
open-circuit voltage E_oc (each machine's battery_current with no resistance); that sum
times E_oc is the power the buffer delivers, and models.base.dc_current gives the
buffer's current for it with the buffer's own resistance. Energy flows are booked as for
the parallel concepts; the generator's shaft work enters the electric machines' loss.

``V`` is the tuple of the plant models' parameter records in ``PLANT`` order, ``X`` the
state records of the engine, the generator and the EM, ``S`` the vehicle's state record.
"""

from __future__ import annotations

from plant_sim import models
from plant_sim.models import (buffer_simple2 as buffer, chassis_simple4 as chassis,
                              controller_series1 as controller,
                              electricmotor_quasistatic2 as em,
                              electricsplit_simple1 as split, engine_scalable1 as engine,
                              fueltank_simple1 as fueltank,
                              generator_quasistatic1_std as generator,
                              inertia_simple1 as inertia)
from plant_sim.models.base import Params, contactor_opens, dc_current, kernel, record

U_MIN = 0.1     # [V] the terminal voltage's floor, (2.4)'s max{0.1, U_batt}

NAME = "concept_series1_std"
# family: the name its model is bound to here, in the order of V; then the controller
MODELS = {"engine": "engine", "fueltank": "fueltank", "inertia": "inertia",
          "generator": "generator", "electricsplit": "split", "chassis": "chassis",
          "buffer": "buffer", "electricmotor": "em", "controller": "controller"}
PLANT = tuple(MODELS)[:-1]          # the families of V; X: engine, generator and EM
ALIAS = {"electricmotor": "em", "electricsplit": "split"}

ENERGY_TERMS = ("fuel", "chem", "ice_shaft", "em_shaft", "gen_shaft", "dc", "engine_loss",
                "battery_loss", "brake_loss", "roll_loss", "drag_loss", "slope_work")
(FUEL, CHEM, ICE_SHAFT, EM_SHAFT, GEN_SHAFT, DC, ENGINE_LOSS, BATTERY_LOSS, BRAKE_LOSS,
 ROLL_LOSS, DRAG_LOSS, SLOPE_WORK) = range(len(ENERGY_TERMS))


class Vehicle:
    """The concept's models (``models.base.Model``, by family) and its state record."""

    def __init__(self, p: dict[str, Params]):
        for family in MODELS:
            models.require(family, globals()[MODELS[family]], p[family]["model"], NAME)
        for family in PLANT:
            setattr(self, ALIAS.get(family, family),
                    models.create(family, p[family]["model"], p[family]))
        self.V = tuple(getattr(self, ALIAS.get(f, f)).P for f in PLANT)
        # at rest, the genset stopped
        self.engine.S = engine.state(p["engine"], 0.0)
        self.generator.S = generator.state(p["generator"], 0.0)
        self.em.S = em.state(p["electricmotor"], 0.0)
        self.X = (self.engine.S, self.generator.S, self.em.S)
        T_amb = float(p["environment"]["T_amb"])
        self.S = record({
            "w_w": 0.0, "w_ice": 0.0,       # wheel and genset shaft speeds [rad/s]
            "soc": self.buffer.SoC_init, "T_batt": T_amb,
            "contactor": True,              # the pack's contactor closed (contactor_opens)
            "m_fuel": self.fueltank.m_fuel_init, "distance": 0.0,
            # inputs held over a tick
            "ice_controller": 0.0, "U_em": 0.0, "U_gen": 0.0,
            "T_brake_control": 0.0, "slope": 0.0, "rho_air": 0.0, "T_amb": T_amb,
            # outputs of the tick's first sub-step
            "T_ice": 0.0, "T_gen": 0.0, "T_clutch": 0.0, "T_brake": 0.0, "fuel_rate": 0.0,
            "a": 0.0,                       # vehicle acceleration dv/dt [m/s^2]
            "energy": [0.0] * len(ENERGY_TERMS)})

    def controller(self, p: Params) -> models.Model:
        return models.create("controller", p["model"], p, u_final=self.chassis.u_final)

    @property
    def energy(self) -> dict[str, float]:
        return dict(zip(ENERGY_TERMS, self.S["energy"].tolist()))

    def kinetic_energy(self) -> float:
        return kinetic_energy(self.V, self.S)


def top_speed_mps(p: dict[str, Params]) -> float:
    """The speed at which the EM reaches its no-load speed at the full buffer's
    open-circuit voltage (its local controller limits U_em to the buffer's voltage):
    v = w_em / u_final r_w. The engine does not turn the wheels."""
    E, bat = (models.create(f, p[f]["model"], p[f]) for f in ("electricmotor", "buffer"))
    return E.no_load_speed(bat.U_max) / p["chassis"]["u_final"] * p["chassis"]["r_w"]


@kernel
def mass(V, S):
    eng, ft, sh, gen, sp, ch, bat, E = V
    return ch.m_init - (ft.m_fuel_init - S.m_fuel)


@kernel
def electrics(V, X, S, w_em, w_g):
    """(T_em, I_em, T_gen, I_batt, U_batt, chemical power): the machines' torques and
    currents and the buffer's current for the split's sum, at the state's voltages and
    SoC. With the contactor open the DC link has no source: neither machine carries a
    current (control holds their terminals at their back-EMF; a genset feeding the EM
    alone is not modelled)."""
    eng, ft, sh, gen, sp, ch, bat, E = V
    X_ice, X_gen, X_em = X
    if not S.contactor:
        return 0.0, 0.0, 0.0, 0.0, buffer.open_circuit_voltage(bat, S.soc, S.T_batt), 0.0
    T_em = em.torque(E, X_em, S.U_em, w_em)
    I_em = em.current(E, X_em, T_em)
    T_gen = generator.torque(gen, X_gen, S.U_gen, w_g)
    I_gen = generator.current(gen, X_gen, T_gen)
    E_oc = buffer.open_circuit_voltage(bat, S.soc, S.T_batt)
    I_0 = split.battery_current(                                      # (2.13) at E_oc
        sp, generator.battery_current(gen, X_gen, I_gen, S.U_gen, E_oc, 0.0),
        em.battery_current(E, X_em, I_em, S.U_em, E_oc, 0.0))
    R = (buffer.resistance(bat, S.soc, S.T_batt) if I_0 >= 0.0
         else buffer.charge_resistance(bat, S.soc, S.T_batt))
    I_b = dc_current(I_0 * E_oc, E_oc, R, U_MIN)
    U_b = buffer.terminal_voltage(bat, S.soc, S.T_batt, I_b)
    return (T_em, I_em, T_gen, I_b, (U_b if U_b > 0.0 else 0.0),
            buffer.chemical_power(bat, S.soc, S.T_batt, I_b))


@kernel
def sense(V, X, S):
    """(w_ice, w_em, w_gb, w_w, v, T_em, I_em, I_batt, U_batt) at the start of a tick;
    w_gb, the final gear's input, is the EM's shaft."""
    eng, ft, sh, gen, sp, ch, bat, E = V
    w_em = S.w_w * ch.u_final
    T_em, I_em, T_gen, I_b, U_b, _ = electrics(V, X, S, w_em, S.w_ice)
    return S.w_ice, w_em, w_em, S.w_w, S.w_w * ch.r_w, T_em, I_em, I_b, U_b


@kernel
def before_step(V, X, S):
    """(SoC, T_batt, U_filt, fuel used, distance, clutch locked) read before the step;
    there is no clutch: 1."""
    eng, ft, sh, gen, sp, ch, bat, E = V
    return (S.soc, S.T_batt, em.voltage(E, X[2], S.U_em), ft.m_fuel_init - S.m_fuel,
            S.distance, 1.0)


@kernel
def kinetic_energy(V, S):
    eng, ft, sh, gen, sp, ch, bat, E = V
    J_v = mass(V, S) * (ch.r_w * ch.r_w) + E.J * (ch.u_final * ch.u_final)
    J_g = inertia.inertia(sh, eng.J, gen.J)
    return 0.5 * (J_v * (S.w_w * S.w_w) + J_g * (S.w_ice * S.w_ice))


@kernel
def control(V, X, S, ctl, soc_est, dt, acc, brake, gear, clutch, w_ice_s, w_em_s, U_batt_s,
            I_batt_s, slope, rho_air, T_amb):
    """The controllers of one tick on the measured signals (controller_series1, the
    local controllers, the SoC estimate); returns (T_demand, T_ice_req, T_em_req,
    T_brake_control, ice_controller, U_em_control, U_em)."""
    eng, ft, sh, gen, sp, ch, bat, E = V
    T_demand, T_ice_req, T_em_req, T_brake_control, T_gen_req, on = controller.step(
        ctl[0], ctl[1], dt, acc, brake, gear != 0, w_em_s, w_ice_s, soc_est.soc_est)
    ice_controller = engine.local_controller(eng, T_ice_req, w_ice_s) if on else 0.0
    U_ctrl = em.local_controller(E, T_em_req, w_em_s, U_batt_s)
    U_em = em.power_electronics(E, U_ctrl)
    U_gen = generator.power_electronics(
        gen, generator.local_controller(gen, T_gen_req, w_ice_s, U_batt_s))
    if not S.contactor:               # no DC link: the terminals show the back-EMF
        U_em = em.back_emf(E, ch.u_final * S.w_w)
        U_gen = generator.back_emf(gen, S.w_ice)
    soc_est.soc_est = buffer.local_controller(bat, soc_est.soc_est, I_batt_s, dt)
    S.ice_controller, S.U_em, S.U_gen, S.T_brake_control = ice_controller, U_em, U_gen, \
        T_brake_control
    S.slope, S.rho_air, S.T_amb = slope, rho_air, T_amb
    return T_demand, T_ice_req, T_em_req, T_brake_control, ice_controller, U_ctrl, U_em


@kernel
def advance(V, X, S, dt, substeps):
    """Integrate the plant over one tick with ``substeps`` explicit steps."""
    eng, ft, sh, gen, sp, ch, bat, E = V
    X_ice, X_gen, X_em = X
    h = dt / substeps
    ic = S.ice_controller
    u_f, r_w = ch.u_final, ch.r_w
    En = S.energy
    for k in range(substeps):
        m = mass(V, S)
        w_w, w_g = S.w_w, S.w_ice
        w_em = u_f * w_w
        T_em, I_em, T_gen, I_b, U_b, P_chem = electrics(V, X, S, w_em, w_g)
        if S.contactor and contactor_opens(bat, S.soc, I_b):
            S.contactor = False                                     # the BMS's trip
            T_em, I_em, T_gen, I_b, U_b, P_chem = electrics(V, X, S, w_em, w_g)
        T_ice = engine.torque(eng, X_ice, ic, w_g)
        mdot = engine.fuel_rate(eng, X_ice, ic, w_g)
        T_drag, T_roll, T_slope = chassis.resistance(ch, w_w, m, S.slope, S.rho_air)
        T_br = chassis.brake_torque(ch, S.T_brake_control, w_w)
        dw_w = (T_em * u_f - T_drag - T_br - T_roll - T_slope) \
            / (m * r_w * r_w + E.J * u_f * u_f)
        dw_g = inertia.acceleration(sh, T_ice, T_gen, eng.J, gen.J)       # (2.8)
        if k == 0:
            S.T_ice, S.T_gen, S.T_brake, S.fuel_rate = T_ice, T_gen, T_br, mdot
            S.a = dw_w * r_w
        En[FUEL] += h * mdot * eng.H
        En[CHEM] += h * P_chem
        En[ICE_SHAFT] += h * T_ice * w_g
        En[EM_SHAFT] += h * T_em * w_em
        En[GEN_SHAFT] += h * T_gen * w_g
        En[DC] += h * U_b * I_b
        En[ENGINE_LOSS] += h * engine.loss_power(eng, X_ice, ic, w_g)
        En[BATTERY_LOSS] += h * (P_chem - U_b * I_b)
        En[BRAKE_LOSS] += h * T_br * w_w
        En[ROLL_LOSS] += h * T_roll * w_w
        En[DRAG_LOSS] += h * T_drag * w_w
        En[SLOPE_WORK] += h * T_slope * w_w
        S.w_w = w_w + h * dw_w
        S.distance += h * w_w * r_w
        S.w_ice = max(0.0, w_g + h * dw_g)
        engine.step(eng, X_ice, h, ic, w_g)
        generator.step(gen, X_gen, h, S.U_gen, w_g)
        em.step(E, X_em, h, S.U_em, w_em)
        soc, T_batt = S.soc, S.T_batt
        S.soc += h * buffer.d_soc(bat, soc, T_batt, I_b)
        S.T_batt += h * buffer.d_temperature(bat, soc, T_batt, I_b, S.T_amb)
        S.m_fuel += h * fueltank.d_mass(ft, mdot)
