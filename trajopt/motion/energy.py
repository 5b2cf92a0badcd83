"""Propulsion power and the energy a timed trajectory draws from the battery.

**Rotary wing.** Zeng, Xu & Zhang, "Energy minimization for wireless communication with
rotary-wing UAV", IEEE Trans. Wireless Commun. 18(4), 2019, Eq. 12: the power of level
forward flight at airspeed ``V`` is the blade profile, induced and parasite power::

    P(V) = P0 (1 + 3 V^2 / U_tip^2)
         + Pi (sqrt(1 + V^4 / (4 v0^4)) - V^2 / (2 v0^2))^(1/2)
         + 1/2 d0 rho s A V^3

with ``P0 = delta / 8 rho s A Omega^3 R^3`` (``= delta / 8 rho s A U_tip^3``), ``Pi = (1 + k)
W^(3/2) / sqrt(2 rho A)`` and the mean induced velocity in hover ``v0 = sqrt(W / (2 rho A))``;
``d0 s A`` is the fuselage's equivalent flat-plate area ``S_FP``. Hovering costs ``P0 + Pi``.
:data:`ZENG2019` is the paper's Table I.

**Fixed wing.** The parabolic drag polar of straight, level flight, as Zeng & Zhang write it
in "Energy-efficient UAV communication with trajectory optimization", IEEE Trans. Wireless
Commun. 16(6), 2017 (their power model for zero acceleration): ``P(V) = c1 V^3 + c2 / V`` with
``c1 = 1/2 rho C_D0 S`` (parasite drag) and ``c2 = 2 W^2 / (pi e AR rho S)`` (induced drag).

**Climb and descent.** A climb at ``v_z > 0`` adds the rate of work against gravity ``W v_z``.
Zeng, Wu & Zhang ("Accessing from the sky: a tutorial on UAV communications for 5G and
beyond", Proc. IEEE 107(12), 2019, Sec. II-C) note that no closed form has been derived for
arbitrary 3-D flight and approximate its energy by the level-flight energy plus the change of
potential energy ``W (h_T - h_0)``, which credits a descent with all of it. Electric drives
recover nothing, so a descent here saves only the fraction ``descent_recovery`` of ``W |v_z|``
(default 0: a descent costs the level-flight power at its horizontal airspeed, never less;
1 is the tutorial's approximation), and the power never drops below the blade profile power
``P0`` of a rotorcraft (its rotors keep turning) or below 0 for a fixed wing (gliding).

**Kinetic energy.** Zeng et al. (2019, Sec. II) add the change of kinetic energy ``1/2 m
(|v_T|^2 - |v_0|^2)`` to the integral of ``P(|v(t)|)``; :func:`energy_wh` does likewise with the
airspeed (zero for a leg from rest to rest in still air).

**Battery.** The drive turns battery power into propulsion power at ``drive_efficiency``; a
:class:`trajopt.motion.vehicle.Vehicle` carries the battery (``battery_wh``, ``battery_usable``,
``battery_reserve``, :meth:`Battery.of`). The power models use the **airspeed**, the ground
velocity minus the wind (:class:`trajopt.motion.wind.Wind`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize_scalar

from ..base.errors import InputError
from .trajectory import Trajectory
from .vehicle import G, Vehicle

if TYPE_CHECKING:  # pragma: no cover
    from .wind import Wind

__all__ = ["RotaryWingPower", "FixedWingPower", "Battery", "power_model", "airspeed",
           "power_along", "energy_wh", "hover_power", "ZENG2019", "ZENG_ZHANG2017",
           "EnergyError", "G"]

Array = NDArray[np.float64]

#: Zeng, Xu & Zhang 2019, Table I: the rotorcraft of the paper's figures (SI). The paper
#: gives ``P0 = 79.86 W``, ``Pi = 88.63 W`` and ``v0 = 4.03 m/s`` from them.
ZENG2019: dict[str, float] = {
    "weight": 20.0,                     # W, N
    "air_density": 1.225,               # rho, kg/m^3
    "rotor_radius": 0.4,                # R, m
    "rotor_disc_area": 0.503,           # A, m^2
    "blade_angular_velocity": 300.0,    # Omega, rad/s
    "rotor_tip_speed": 120.0,           # U_tip = Omega R, m/s
    "blade_count": 4,                   # b
    "blade_chord": 0.0157,              # c, m
    "rotor_solidity": 0.05,             # s = b c / (pi R)
    "fuselage_flat_plate_area": 0.0151,  # S_FP, m^2
    "fuselage_drag_ratio": 0.6,         # d0 = S_FP / (s A)
    "induced_power_factor": 0.1,        # k
    "profile_drag_coefficient": 0.012,  # delta
}

#: Zeng & Zhang 2017, the fixed wing of their numerical results: ``c1`` (kg/m) and ``c2``
#: (kg m^3 / s^4), so that ``P(V) = c1 V^3 + c2 / V`` in W.
ZENG_ZHANG2017: dict[str, float] = {"c1": 9.26e-4, "c2": 2250.0}


class EnergyError(InputError):
    """Input the energy model cannot use; the message names the argument and the value."""


def _bounded_min(f: Callable[[float], float], hi: float) -> float:
    r = minimize_scalar(f, bounds=(1e-6, hi), method="bounded", options={"xatol": 1e-9})
    return float(r.x)


@dataclass(frozen=True)
class RotaryWingPower:
    """Zeng, Xu & Zhang 2019, Eq. 12, plus climb (module docstring); powers in W.

    ``blade_profile`` P0 (W), ``induced`` Pi (W), ``tip_speed`` U_tip (m/s),
    ``induced_velocity`` v0 (m/s), ``parasite`` the coefficient ``1/2 d0 rho s A`` (kg/m) of
    V^3, ``weight`` W (N), ``descent_recovery`` and ``efficiency`` (propulsion / battery power).
    """

    blade_profile: float
    induced: float
    tip_speed: float
    induced_velocity: float
    parasite: float
    weight: float
    descent_recovery: float = 0.0
    efficiency: float = 1.0

    @classmethod
    def from_parameters(cls, weight: float, air_density: float, rotor_disc_area: float,
                        rotor_tip_speed: float, rotor_solidity: float,
                        profile_drag_coefficient: float, induced_power_factor: float,
                        fuselage_drag_area: float, descent_recovery: float = 0.0,
                        efficiency: float = 1.0) -> RotaryWingPower:
        """The model of the rotor and airframe parameters (Eq. 12's definitions)."""
        rho, A, W = air_density, rotor_disc_area, weight
        return cls(
            blade_profile=profile_drag_coefficient / 8 * rho * rotor_solidity * A
            * rotor_tip_speed**3,
            induced=(1 + induced_power_factor) * W**1.5 / math.sqrt(2 * rho * A),
            tip_speed=rotor_tip_speed,
            induced_velocity=math.sqrt(W / (2 * rho * A)),
            parasite=0.5 * rho * fuselage_drag_area,
            weight=W, descent_recovery=descent_recovery, efficiency=efficiency,
        )

    @classmethod
    def zeng2019(cls) -> RotaryWingPower:
        """The paper's own vehicle (:data:`ZENG2019`; its ``d0 s A``, not the rounded S_FP)."""
        t = ZENG2019
        return cls.from_parameters(
            t["weight"], t["air_density"], t["rotor_disc_area"],
            t["blade_angular_velocity"] * t["rotor_radius"], t["rotor_solidity"],
            t["profile_drag_coefficient"], t["induced_power_factor"],
            t["fuselage_drag_ratio"] * t["rotor_solidity"] * t["rotor_disc_area"])

    @classmethod
    def from_vehicle(cls, v: Vehicle) -> RotaryWingPower:
        return cls.from_parameters(v.weight, v.air_density, v.rotor_disc_area,
                                   v.rotor_tip_speed, v.rotor_solidity,
                                   v.profile_drag_coefficient, v.induced_power_factor,
                                   v.fuselage_drag_area, v.descent_recovery,
                                   v.drive_efficiency)

    def level(self, speed: ArrayLike) -> Array:
        """Propulsion power (W) of level flight at airspeed ``speed`` (m/s): Eq. 12."""
        V = np.abs(np.asarray(speed, float))
        v0 = self.induced_velocity
        x = V * V / (2.0 * v0 * v0)
        # sqrt(1 + x^2) - x, written without the cancellation of large x
        induced = 1.0 / (np.sqrt(1.0 + x * x) + x)
        return (self.blade_profile * (1.0 + 3.0 * V * V / self.tip_speed**2)
                + self.induced * np.sqrt(induced) + self.parasite * V**3)

    @property
    def floor(self) -> float:
        """The least propulsion power in any descent: the blade profile power P0."""
        return self.blade_profile

    @property
    def hover(self) -> float:
        """Propulsion power of hover, ``P0 + Pi`` (W)."""
        return self.blade_profile + self.induced

    def max_endurance_speed(self) -> float:
        """Airspeed (m/s) of least power: the longest time aloft per joule."""
        return _bounded_min(lambda v: float(self.level(v)), 10.0 * self.tip_speed)

    def max_range_speed(self) -> float:
        """Airspeed (m/s) of least energy per metre (least ``P(V) / V``)."""
        return _bounded_min(lambda v: float(self.level(v)) / v, 10.0 * self.tip_speed)

    def __call__(self, horizontal: ArrayLike, vertical: ArrayLike = 0.0) -> Array:
        """Battery power (W) at horizontal airspeed ``horizontal`` and vertical speed
        ``vertical`` (m/s, up positive), broadcast together."""
        return _with_climb(self, horizontal, vertical)


@dataclass(frozen=True)
class FixedWingPower:
    """The parabolic drag polar ``P(V) = c1 V^3 + c2 / V`` (Zeng & Zhang 2017) plus climb;
    ``c1`` kg/m, ``c2`` kg m^3/s^4, ``weight`` N, powers in W."""

    c1: float
    c2: float
    weight: float
    descent_recovery: float = 0.0
    efficiency: float = 1.0

    @classmethod
    def from_vehicle(cls, v: Vehicle) -> FixedWingPower:
        """``c1 = 1/2 rho C_D0 S`` and ``c2 = 2 W^2 / (pi e AR rho S)``."""
        rho, S = v.air_density, v.wing_area
        return cls(c1=0.5 * rho * v.zero_lift_drag * S,
                   c2=2.0 * v.weight**2 / (math.pi * v.oswald_efficiency * v.aspect_ratio
                                           * rho * S),
                   weight=v.weight, descent_recovery=v.descent_recovery,
                   efficiency=v.drive_efficiency)

    def level(self, speed: ArrayLike) -> Array:
        """Propulsion power (W) of level flight at airspeed ``speed`` (m/s; a fixed wing
        needs ``speed > 0``: the power at 0 is infinite)."""
        V = np.abs(np.asarray(speed, float))
        with np.errstate(divide="ignore"):
            return self.c1 * V**3 + self.c2 / V

    floor = 0.0

    def max_endurance_speed(self) -> float:
        """``(c2 / (3 c1))^(1/4)``: the airspeed of least power."""
        return (self.c2 / (3.0 * self.c1)) ** 0.25

    def max_range_speed(self) -> float:
        """``(c2 / c1)^(1/4)``: the airspeed of least energy per metre."""
        return (self.c2 / self.c1) ** 0.25

    def __call__(self, horizontal: ArrayLike, vertical: ArrayLike = 0.0) -> Array:
        """Battery power (W) at horizontal airspeed and vertical speed (m/s, up positive)."""
        return _with_climb(self, horizontal, vertical)


def _with_climb(model: Any, horizontal: ArrayLike, vertical: ArrayLike) -> Array:
    """Level power plus ``W v_z`` in a climb, less ``descent_recovery W |v_z|`` in a descent
    (never below the model's floor), divided by the drive efficiency."""
    level = model.level(horizontal)
    vz = np.asarray(vertical, float)
    wz = model.weight * vz
    p = np.where(vz > 0, level + wz,
                 np.maximum(level + model.descent_recovery * wz, model.floor))
    return p / model.efficiency


def power_model(vehicle: Vehicle) -> RotaryWingPower | FixedWingPower:
    """The power model of a vehicle's kind, with its parameters."""
    if not isinstance(vehicle, Vehicle):
        raise EnergyError(f"vehicle: need a trajopt.motion.vehicle.Vehicle, got "
                          f"{type(vehicle).__name__}")
    if vehicle.fixed_wing:
        return FixedWingPower.from_vehicle(vehicle)
    return RotaryWingPower.from_vehicle(vehicle)


@dataclass(frozen=True)
class Battery:
    """A battery's energy budget (Wh): ``capacity_wh`` nameplate, ``usable`` fraction of it
    that can be drawn, ``reserve`` fraction of the usable energy kept on landing."""

    capacity_wh: float
    usable: float
    reserve: float

    @classmethod
    def of(cls, vehicle: Vehicle) -> Battery:
        return cls(vehicle.battery_wh, vehicle.battery_usable, vehicle.battery_reserve)

    @property
    def usable_wh(self) -> float:
        """Wh that can be drawn from full to empty."""
        return self.capacity_wh * self.usable

    @property
    def available_wh(self) -> float:
        """Wh a flight may draw from full before the reserve: ``usable_wh (1 - reserve)``."""
        return self.usable_wh * (1.0 - self.reserve)

    def state_of_charge(self, used_wh: ArrayLike) -> Array:
        """Remaining fraction of the usable energy after drawing ``used_wh`` from full (the
        figure an autopilot's battery estimate shows; the reserve is ``reserve``)."""
        return 1.0 - np.asarray(used_wh, float) / self.usable_wh

    def suffices(self, used_wh: float) -> bool:
        """Whether a flight of ``used_wh`` lands with at least the reserve."""
        return float(used_wh) <= self.available_wh * (1 + 1e-12)


def airspeed(trajectory: Trajectory, t: ArrayLike, wind: Wind | None = None,
             terrain: Callable[[Array, Array], Array] | None = None) -> Array:
    """Air velocity (m/s) ``(..., 3)`` at times ``t``: ground velocity minus the wind at the
    vehicle's position. ``terrain(x, y)`` gives the ground height in scenario units for the
    wind's height above ground (None: flat ground at z = 0)."""
    v = trajectory.velocity(t)
    if wind is None or wind.calm:
        return v
    p = trajectory.position(t)
    ground = 0.0 if terrain is None else np.asarray(terrain(p[..., 0], p[..., 1]), float)
    return v - wind.velocity(p, ground, trajectory.scale)


def power_along(trajectory: Trajectory, vehicle: Vehicle, t: ArrayLike,
                wind: Wind | None = None,
                terrain: Callable[[Array, Array], Array] | None = None) -> Array:
    """Battery power (W) at times ``t`` of ``trajectory`` flown by ``vehicle``, from its
    airspeed (horizontal into the level-flight power, vertical into the climb term)."""
    va = airspeed(trajectory, t, wind, terrain)
    return power_model(vehicle)(np.linalg.norm(va[..., :2], axis=-1), va[..., 2])


#: Gauss-Legendre nodes per knot interval of the trajectory (knots are <= 0.5 s apart).
_NODES = np.polynomial.legendre.leggauss(6)


def energy_wh(trajectory: Trajectory, vehicle: Vehicle, wind: Wind | None = None,
              terrain: Callable[[Array, Array], Array] | None = None,
              hold_s: float = 0.0) -> float:
    """Energy (Wh) drawn from the battery to fly ``trajectory`` with ``vehicle``.

    The battery power (:func:`power_along`) integrated over time by 6-point Gauss-Legendre
    quadrature on every interval between the trajectory's knots, plus the change of kinetic
    energy in the air (Zeng et al. 2019; module docstring), divided by the drive efficiency.
    ``wind`` (:class:`trajopt.motion.wind.Wind`) makes the airspeed the ground velocity minus the
    wind; ``terrain(x, y)`` (scenario units) gives the ground under a height profile.
    ``hold_s`` adds that many seconds of hover at the end (a multirotor holding station; a
    fixed wing's hold is not modelled here and raises).
    """
    if not isinstance(trajectory, Trajectory):
        raise EnergyError(f"trajectory: need a trajopt.Trajectory, got "
                          f"{type(trajectory).__name__}")
    model = power_model(vehicle)
    hold = float(hold_s)
    if not (math.isfinite(hold) and hold >= 0):
        raise EnergyError(f"hold_s: must be a number >= 0, got {hold_s!r}")
    if hold > 0 and vehicle.fixed_wing:
        raise EnergyError("hold_s: a fixed wing cannot hover; time its loiter as a trajectory")
    joules = 0.0
    tk = trajectory.times
    if len(tk) >= 2:
        x, w = _NODES
        h = np.diff(tk)
        t = tk[:-1, None] + 0.5 * h[:, None] * (x[None, :] + 1.0)
        p = power_along(trajectory, vehicle, t, wind, terrain)
        joules = float((p * (0.5 * h[:, None] * w[None, :])).sum())
        va = airspeed(trajectory, np.array([0.0, trajectory.duration]), wind, terrain)
        dk = 0.5 * vehicle.mass * float((va[1] ** 2).sum() - (va[0] ** 2).sum())
        joules += dk / model.efficiency
    if hold > 0:
        end = trajectory.position(trajectory.duration)
        ground = 0.0 if terrain is None else float(np.asarray(terrain(end[0], end[1])))
        wv = np.zeros(3) if wind is None else wind.velocity(end, ground, trajectory.scale)
        joules += float(model(np.linalg.norm(wv[:2]), 0.0)) * hold
    return joules / 3600.0


def hover_power(vehicle: Vehicle) -> float:
    """Battery power (W) of a multirotor hovering in still air."""
    return float(power_model(vehicle)(0.0, 0.0))

