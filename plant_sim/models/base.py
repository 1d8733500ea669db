"""One interface per component family (spec 1.1, Chapter 2: every model of a family
uses the same input and output signals).

Models hold parameters and discrete controller state; continuous plant states
(speeds, SoC, filters, temperatures) belong to the concept, whose solver calls the
models' algebraic equations and state derivatives. Signals are SI floats.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, NamedTuple

Params = dict[str, Any]


class Conditions(NamedTuple):
    v_ref: float      # reference speed [m/s]
    slope: float      # road slope [rad]
    p_amb: float      # ambient pressure [Pa]
    T_amb: float      # ambient temperature [K]
    rho_air: float    # air density [kg/m^3]


class DriverOutput(NamedTuple):
    acc: float        # accelerator pedal [0..1]
    brake: float      # brake pedal [0..1]
    gear: int         # selected gear, 0 = neutral
    clutch: float     # clutch control, 1 = engaged, 0 = pedal pressed


class ControllerOutput(NamedTuple):
    T_demand: float         # torque demand at the mechanical join [N m]
    T_ice_req: float        # filtered ICE torque request [N m]
    T_em_req: float         # filtered EM torque request [N m]
    T_brake_control: float  # filtered friction-brake torque at the wheels [N m]


class Environment(ABC):
    @abstractmethod
    def conditions(self, t_s: float) -> Conditions: ...


class VehicleDriver(ABC):
    @abstractmethod
    def step(self, dt: float, v_ref: float, v: float) -> DriverOutput:
        """Advance one controller period with reference and actual speed [m/s]."""


class Controller(ABC):
    @abstractmethod
    def step(self, dt: float, driver: DriverOutput, w_ice_sens: float,
             soc_est: float) -> ControllerOutput:
        """Pedals and sensors to filtered torque requests, one controller period."""


class Engine(ABC):
    displacement: float   # [m^3]

    @abstractmethod
    def local_controller(self, T_ice_req: float, w_ice_sens: float) -> float:
        """Fuel command ice_controller = p_mf * V_d [J per cycle]."""

    @abstractmethod
    def torque(self, ice_controller: float, w_ice: float) -> float: ...

    @abstractmethod
    def fuel_rate(self, ice_controller: float, w_ice: float) -> float:
        """Fuel mass flow [kg/s]."""

    @abstractmethod
    def loss_power(self, ice_controller: float, w_ice: float) -> float:
        """Fuel power not delivered at the crank [W] (thermodynamic and friction losses)."""

    @abstractmethod
    def full_load_torque(self, w_ice: float) -> float: ...


class FuelTank(ABC):
    m_fuel_init: float

    @abstractmethod
    def d_mass(self, fuel_rate: float) -> float:
        """Rate of change of the fuel in the tank [kg/s]."""


class Clutch(ABC):
    J: float            # flywheel and clutch inertia on the engine side [kg m^2]
    slip_speed: float   # [rad/s]

    @abstractmethod
    def slip_torque(self, ctrl: float, dw: float) -> float:
        """Torque transmitted while slipping with speed difference dw = w_in - w_out."""

    @abstractmethod
    def capacity(self, ctrl: float) -> float:
        """Largest torque the clutch transmits without slipping [N m]."""


class MechanicalJoin(ABC):
    u_em: float

    @abstractmethod
    def torque(self, T_em: float, T_clutch: float) -> float: ...

    @abstractmethod
    def w_em(self, w_mj: float) -> float: ...


class Gearbox(ABC):
    n_gears: int

    @abstractmethod
    def ratio(self, gear: int) -> float: ...

    @abstractmethod
    def inertia(self, gear: int) -> float:
        """Input-referred gearbox inertia [kg m^2]."""

    @abstractmethod
    def loss_torque(self, gear: int, w_in: float) -> float: ...

    @abstractmethod
    def output_torque(self, gear: int, T_in: float, T_loss: float) -> float: ...


class Chassis(ABC):
    r_w: float
    u_final: float
    m_init: float

    @abstractmethod
    def resistance(self, w_w: float, m: float, slope: float, rho_air: float
                   ) -> tuple[float, float, float]:
        """(T_drag, T_roll, T_slope) at the wheels [N m]."""

    @abstractmethod
    def brake_torque(self, T_brake_control: float, w_w: float) -> float: ...


class Buffer(ABC):
    n_cells: float          # cells in use (a short circuit lowers it)
    capacity_As: float      # [A s]
    mass: float             # [kg]

    @abstractmethod
    def local_controller(self, soc_est: float, I_batt_sens: float, dt: float) -> float:
        """The battery controller's SoC estimate after one period of measured current."""

    @abstractmethod
    def open_circuit_voltage(self, soc: float) -> float:
        """Pack open-circuit voltage n * U_oc(SoC) [V]."""

    @abstractmethod
    def resistance(self) -> float:
        """Pack inner resistance n * R_i [ohm]."""

    @abstractmethod
    def d_soc(self, I_batt: float) -> float: ...

    @abstractmethod
    def d_temperature(self, I_batt: float, T_batt: float, T_amb: float) -> float: ...


class ElectricMotor(ABC):
    tau_U: float
    J: float

    @abstractmethod
    def local_controller(self, T_em_req: float, w_em_sens: float, U_batt_sens: float) -> float:
        """U_em_control [V]."""

    @abstractmethod
    def power_electronics(self, U_em_control: float) -> float:
        """Voltage applied to the machine, U_em [V]."""

    @abstractmethod
    def torque(self, U_filt: float, w_em: float) -> float: ...

    @abstractmethod
    def current(self, T_em: float) -> float:
        """Machine current I_em [A]."""

    @abstractmethod
    def battery_current(self, I_em: float, U_filt: float, E_oc: float, R_batt: float) -> float:
        """I_batt [A], solved with the battery's U_batt = E_oc - R_batt * I_batt."""


FAMILIES: dict[str, type] = {
    "environment": Environment,
    "driver": VehicleDriver,
    "controller": Controller,
    "engine": Engine,
    "fueltank": FuelTank,
    "clutch": Clutch,
    "mechanicaljoin": MechanicalJoin,
    "gearbox": Gearbox,
    "chassis": Chassis,
    "buffer": Buffer,
    "electricmotor": ElectricMotor,
}
