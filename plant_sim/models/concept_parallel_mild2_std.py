"""concept_parallel_mild2_std (spec 2.1.2, 3.1): the vehicle's wiring and its solver.

Engine and flywheel -- clutch -- mechanical join with the EM -- gearbox -- final
gear -- wheels; battery on the EM's DC side. The continuous states (speeds, U_filt,
SoC, battery temperature, fuel) are integrated here with fixed explicit steps; the
component models only give equations. Mechanical degrees of freedom depend on the
mode: the wheel speed w_w always, the engine side w_ice while the clutch slips or is
open, and the free input shaft w_mj in neutral. Mode changes conserve angular
momentum (clutch lock, synchroniser at a gear change) and book the kinetic energy
they destroy as clutch or synchroniser loss, so the energy balance can be checked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from plant_sim import models
from plant_sim.cycles import Cycle
from plant_sim.models.base import Params

ENERGY_TERMS = ("fuel", "chem", "ice_shaft", "em_shaft", "dc", "engine_loss",
                "battery_loss", "clutch_loss", "sync_loss", "gearbox_loss",
                "brake_loss", "roll_loss", "drag_loss", "slope_work")


@dataclass
class Sensed:
    """True signals that depend on the state only, at the start of a tick."""
    w_ice: float
    w_em: float
    w_gb: float
    w_w: float
    v: float
    T_em: float
    I_em: float
    I_batt: float
    U_batt: float


class ConceptParallelMild2Std:
    def __init__(self, p: dict[str, Params], cycle: Cycle):
        self.environment = models.create("environment", p["environment"]["model"],
                                         p["environment"], cycle=cycle)
        self.engine = models.create("engine", p["engine"]["model"], p["engine"])
        self.fueltank = models.create("fueltank", p["fueltank"]["model"], p["fueltank"])
        self.clutch = models.create("clutch", p["clutch"]["model"], p["clutch"])
        self.mj = models.create("mechanicaljoin", p["mechanicaljoin"]["model"],
                                p["mechanicaljoin"])
        self.gearbox = models.create("gearbox", p["gearbox"]["model"], p["gearbox"])
        self.chassis = models.create("chassis", p["chassis"]["model"], p["chassis"])
        self.buffer = models.create("buffer", p["buffer"]["model"], p["buffer"])
        self.em = models.create("electricmotor", p["electricmotor"]["model"],
                                p["electricmotor"])
        # states
        # at rest in neutral, the engine idling with the clutch engaged
        self.w_w = 0.0                      # wheel speed [rad/s]
        self.w_mj = self.engine.w_idle      # input shaft in neutral [rad/s]
        self.w_ice = self.engine.w_idle     # engine side of the clutch [rad/s]
        self.locked = True                  # clutch locked (engine side moves with w_mj)
        self.slip_sign = 1.0                # slip direction when an overload breaks the lock
        self.U_filt = self.em.k_a * self.engine.w_idle   # (3.5) at the idle back-EMF [V]
        self.soc = self.buffer.SoC_init
        self.T_batt = p["environment"]["T_amb"]
        self.m_fuel = self.fueltank.m_fuel_init
        self.distance = 0.0
        # inputs held over a tick
        self.gear, self.ctrl = 0, 1.0
        self.ice_controller = 0.0
        self.U_em = 0.0
        self.T_brake_control = 0.0
        self.slope, self.rho_air, self.T_amb = 0.0, self.environment.rho_air, self.T_batt
        # outputs of the tick's first sub-step
        self.T_ice = self.T_clutch = self.T_brake = self.fuel_rate = 0.0
        self.energy = dict.fromkeys(ENERGY_TERMS, 0.0)

    # -- kinematics -----------------------------------------------------------------
    def total_ratio(self) -> float:
        return self.gearbox.ratio(self.gear) * self.chassis.u_final

    def mass(self) -> float:
        return self.chassis.m_init - (self.fueltank.m_fuel_init - self.m_fuel)

    def _w_mj(self) -> float:
        return self.total_ratio() * self.w_w if self.gear else self.w_mj

    def _electrics(self, w_em: float) -> tuple[float, float, float, float, float]:
        em, bat = self.em, self.buffer
        T_em = em.torque(self.U_filt, w_em)
        I_em = em.current(T_em)
        E = bat.open_circuit_voltage(self.soc)
        R = bat.resistance()
        I_b = em.battery_current(I_em, self.U_filt, E, R)
        U_b = E - R * I_b
        return T_em, I_em, I_b, (U_b if U_b > 0.0 else 0.0), E   # U_batt = max{0, .}

    def sense(self) -> Sensed:
        w_mj = self._w_mj()
        w_em = self.mj.w_em(w_mj)
        T_em, I_em, I_b, U_b, _ = self._electrics(w_em)
        return Sensed(w_mj if self.locked else self.w_ice, w_em,
                      self.w_w * self.chassis.u_final, self.w_w, self.w_w * self.chassis.r_w,
                      T_em, I_em, I_b, U_b)

    def kinetic_energy(self) -> float:
        J_e = self.engine.J + self.clutch.J
        J_m = self.gearbox.inertia(self.gear) + self.em.J * self.mj.u_em ** 2
        w_mj = self._w_mj()
        w_ice = w_mj if self.locked else self.w_ice
        return 0.5 * (self.mass() * self.chassis.r_w ** 2 * self.w_w ** 2
                      + J_m * w_mj ** 2 + J_e * w_ice ** 2)

    # -- inputs of a tick -----------------------------------------------------------
    def set_inputs(self, gear: int, ctrl: float, ice_controller: float, U_em: float,
                   T_brake_control: float, slope: float, rho_air: float, T_amb: float) -> None:
        if ctrl <= 0.0 and self.locked:
            self._unlock()
        if gear != self.gear:
            self._change_gear(gear)
        self.ctrl = ctrl
        self.ice_controller, self.U_em, self.T_brake_control = ice_controller, U_em, T_brake_control
        self.slope, self.rho_air, self.T_amb = slope, rho_air, T_amb

    def _unlock(self, T_carried: float = 0.0) -> None:
        self.w_ice = self._w_mj()
        self.locked = False
        self.slip_sign = 1.0 if T_carried >= 0.0 else -1.0

    def _change_gear(self, gear: int) -> None:
        """Synchroniser: the input shaft takes the new ratio's speed, momentum kept."""
        ke0 = self.kinetic_energy()
        w_mj = self._w_mj()
        J_m = self.gearbox.inertia(self.gear) + self.em.J * self.mj.u_em ** 2
        if self.locked:
            J_m += self.engine.J + self.clutch.J
        J_v = self.mass() * self.chassis.r_w ** 2
        self.gear = gear
        if gear:
            Gr = self.total_ratio()
            self.w_w = (J_v * self.w_w + Gr * J_m * w_mj) / (J_v + Gr * Gr * J_m)
        else:
            self.w_mj = w_mj
        self.energy["sync_loss"] += ke0 - self.kinetic_energy()

    # -- solver ---------------------------------------------------------------------
    def advance(self, dt: float, substeps: int) -> None:
        """Integrate the plant over one tick with ``substeps`` explicit steps."""
        eng, cl, gb, ch, bat, em, mj = (self.engine, self.clutch, self.gearbox, self.chassis,
                                        self.buffer, self.em, self.mj)
        h = dt / substeps
        aU = 1.0 - math.exp(-h / em.tau_U)     # exact step of 1/(0.1 s + 1), input held
        gear, ctrl, ic = self.gear, self.ctrl, self.ice_controller
        u_f, r_w, u_em = ch.u_final, ch.r_w, mj.u_em
        Gr = gb.ratio(gear) * u_f
        J_e = eng.J + cl.J
        J_m = gb.inertia(gear) + em.J * u_em * u_em
        E = self.energy
        for k in range(substeps):
            m = self.mass()
            w_w = self.w_w
            w_mj = Gr * w_w if gear else self.w_mj
            locked = self.locked
            w_ice = w_mj if locked else self.w_ice
            w_em = mj.w_em(w_mj)
            T_em, I_em, I_b, U_b, E_oc = self._electrics(w_em)
            T_ice = eng.torque(ic, w_ice)
            mdot = eng.fuel_rate(ic, w_ice)
            if locked:
                T_c = T_ice
            else:
                dw = w_ice - w_mj
                T_c = cl.slip_torque(ctrl, dw if dw != 0.0 else self.slip_sign)
            T_mj = mj.torque(T_em, T_c)
            T_loss = gb.loss_torque(gear, w_mj)
            T_drag, T_roll, T_slope = ch.resistance(w_w, m, self.slope, self.rho_air)
            T_br = ch.brake_torque(self.T_brake_control, w_w)
            J_side = J_m + (J_e if locked else 0.0)
            if gear:
                T_gb = gb.output_torque(gear, T_mj, T_loss)
                dw_w = (T_gb * u_f - T_drag - T_br - T_roll - T_slope) \
                    / (m * r_w * r_w + J_side * Gr * Gr)            # (3.12.3) chassis
                dw_mj = Gr * dw_w
                P_gb = T_mj * w_mj - T_gb * u_f * w_w
            else:
                dw_w = (-T_drag - T_br - T_roll - T_slope) / (m * r_w * r_w)
                dw_mj = (T_mj - T_loss) / J_side
                P_gb = T_loss * w_mj
            if locked:
                T_c = T_ice - J_e * dw_mj        # torque the locked clutch carries
                unlock = abs(T_c) > cl.capacity(ctrl)
            else:
                dw_ice = (T_ice - T_c) / J_e
                E["clutch_loss"] += h * T_c * (w_ice - w_mj)
            if k == 0:
                self.T_ice, self.T_clutch, self.T_brake, self.fuel_rate = T_ice, T_c, T_br, mdot
            # energy flows over the step
            E["fuel"] += h * mdot * eng.H
            E["chem"] += h * E_oc * I_b
            E["ice_shaft"] += h * T_ice * w_ice
            E["em_shaft"] += h * T_em * w_em
            E["dc"] += h * U_b * I_b
            E["engine_loss"] += h * eng.loss_power(ic, w_ice)
            E["battery_loss"] += h * (E_oc - U_b) * I_b
            E["gearbox_loss"] += h * P_gb
            E["brake_loss"] += h * T_br * w_w
            E["roll_loss"] += h * T_roll * w_w
            E["drag_loss"] += h * T_drag * w_w
            E["slope_work"] += h * T_slope * w_w
            # explicit step of the states
            self.w_w = w_w + h * dw_w
            self.distance += h * w_w * r_w
            if not gear:
                self.w_mj = w_mj + h * dw_mj
            self.U_filt += aU * (self.U_em - self.U_filt)
            self.soc += h * bat.d_soc(I_b)
            self.T_batt += h * bat.d_temperature(I_b, self.T_batt, self.T_amb)
            self.m_fuel += h * self.fueltank.d_mass(mdot)
            if locked:
                if unlock:
                    self._unlock(T_c)
            else:
                self.w_ice = max(0.0, w_ice + h * dw_ice)
                if ctrl > 0.0:
                    self._maybe_lock(w_ice - w_mj, J_e, J_m, Gr, m * r_w * r_w)

    def _maybe_lock(self, dw_before: float, J_e: float, J_m: float, Gr: float,
                    J_v: float) -> None:
        w_mj = self._w_mj()
        dw = self.w_ice - w_mj
        crossed = (dw > 0.0) != (dw_before > 0.0) and dw_before != 0.0
        closing = abs(dw) < self.clutch.slip_speed and abs(dw) < abs(dw_before)
        if not (crossed or closing):     # an overloaded clutch keeps slipping
            return
        ke0 = self.kinetic_energy()
        J_d = J_m + (J_v / (Gr * Gr) if self.gear else 0.0)    # driveline at the join
        w = (J_e * self.w_ice + J_d * w_mj) / (J_e + J_d)        # momentum kept
        if self.gear:
            self.w_w = w / Gr
        else:
            self.w_mj = w
        self.locked = True
        self.energy["clutch_loss"] += ke0 - self.kinetic_energy()


MODEL = ConceptParallelMild2Std
