"""controller_parallel_mild2 (spec 3.11, 3.12.2): pedals to a torque demand at the
mechanical join, the energy management of 3.11, and three 0.1 s filters.

The listing's ``Tbrake`` is a negative wheel torque; the chassis takes
``T_brake_control = -Tbrake`` >= 0. ``Gr`` is the total ratio from the join to the
wheels; in neutral the demand is already a wheel torque (Gr = 1), which is why the
listing's gear == 0 branches write ``Tdemand`` without ``Gr``. The listing's
SoC-upper-limit branch also omits ``Gr``; it is applied there too, or braking
above the limit would be 1/Gr as strong.
"""

from __future__ import annotations

import math

from plant_sim.models.base import ControllerOutput, DriverOutput, Engine, Params, Controller


class ControllerParallelMild2(Controller):
    def __init__(self, p: Params, engine: Engine, ratios: list[float], u_final: float,
                 u_em: float):
        self.SoC_ref = p["SoC_ref"]
        self.SoC_upper = p["SoC_upper_limit"]
        self.ramp = p["soc_ramp"]
        self.em_share = p["em_share"]
        self.max_em = p["max_em_torque"]
        self.max_em_brake = p["max_em_brake_torque"]
        self.tau = p["tau_filter"]
        self.T_brake_max = p["T_brake_max"]
        self.engine = engine
        self.ratios = ratios
        self.u_final = u_final
        self.u_em = u_em
        self.T_ice = self.T_em = self.T_brake = 0.0    # filter states (3.12.2)
        self._dt = None
        self._a = 0.0

    def total_ratio(self, gear: int) -> float:
        return self.ratios[gear - 1] * self.u_final if gear > 0 else 1.0

    def energy_management(self, T_demand: float, soc: float, gear: int, connected: bool
                          ) -> tuple[float, float, float]:
        """The m-code of 3.11: returns (Tice, Tem, Tbrake), Tbrake <= 0 at the wheels."""
        Gr, uem = self.total_ratio(gear), self.u_em
        Tice = Tem = Tbrake = 0.0
        if T_demand < 0:
            if soc > self.SoC_upper:
                Tbrake = T_demand * Gr
            elif -self.max_em_brake < T_demand:
                if gear == 0:            # EM not connected to the wheels
                    Tbrake = T_demand * Gr
                else:
                    Tem = T_demand / uem
            else:
                if gear == 0:
                    Tbrake = T_demand * Gr
                else:
                    Tem = -self.max_em_brake
                    Tbrake = (T_demand + self.max_em_brake) * Gr
            return Tice, Tem, Tbrake
        socDiff = soc - self.SoC_ref
        if socDiff > 0:
            if socDiff < self.ramp:          # "to get a smoother mode shift"
                maxLocal = (1.0 / self.ramp) * socDiff * self.max_em
            else:
                maxLocal = self.max_em
        else:
            maxLocal = 0.0                   # do not use the EM at all
        if not connected:                    # ICE not connected to the wheels
            if gear != 0:
                Tem = T_demand if T_demand < maxLocal else maxLocal
        elif gear != 0:
            if T_demand < self.em_share * maxLocal:   # 70 % of Tem to save battery
                Tem = T_demand / uem
            else:
                Tem = self.em_share * maxLocal
                Tice = T_demand - Tem * uem
        return Tice, Tem, Tbrake

    def step(self, dt: float, driver: DriverOutput, w_ice_sens: float,
             soc_est: float) -> ControllerOutput:
        if dt != self._dt:                   # exact discretisation of 1/(tau s + 1)
            self._dt, self._a = dt, 1.0 - math.exp(-dt / self.tau)
        T_acc = driver.acc * (self.engine.full_load_torque(w_ice_sens)
                              + self.em_share * self.max_em)
        T_brk = driver.brake * self.T_brake_max / self.total_ratio(driver.gear)
        T_demand = T_acc - T_brk                               # (3.12.2)
        Tice, Tem, Tbrake = self.energy_management(T_demand, soc_est, driver.gear,
                                                   driver.clutch >= 1.0)
        a = self._a
        self.T_ice += a * (Tice - self.T_ice)
        self.T_em += a * (Tem - self.T_em)
        self.T_brake += a * (-Tbrake - self.T_brake)
        return ControllerOutput(T_demand, self.T_ice, self.T_em, self.T_brake)


MODEL = ControllerParallelMild2
