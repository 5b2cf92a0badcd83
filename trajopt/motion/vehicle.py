"""The vehicle that flies a path: speed, acceleration, climb and turn limits (SI units).

A :class:`Vehicle` is the scenario's ``[vehicle]`` table (docs/vehicle-and-trajectories.md).
Every number is SI (m, m/s, m/s^2), independent of the scenario's length ``units``; the
library converts with the scenario's ``scale`` (metres per unit) where it meets geometry.
The defaults describe a typical survey quadrotor of the 2-5 kg class (DJI Matrice 300 /
Mavic 3 Enterprise, Freefly Astro, a PX4 ``x500``): it *can* fly 12 m/s, surveys at 10 m/s,
is tuned for 3 m/s^2 of manoeuvre (PX4's ``MPC_ACC_HOR`` default is 3, ArduCopter's
``WPNAV_ACCEL`` 2.5), climbs 4 m/s and sinks 3 m/s (PX4 ``MPC_Z_VEL_MAX_UP`` 3,
``MPC_Z_VEL_MAX_DN`` 1.5-3; ArduCopter ``PILOT_SPEED_UP`` 2.5), and its position controller
holds the planned path to within about a metre (``tracking_margin``) in light wind.

A ``fixed_wing`` vehicle must also state its stall-safe ``min_speed`` and ``min_turn_radius``
(both > 0); a ``multirotor`` hovers, so its ``min_speed`` is 0 and it turns on the spot.

The energy fields (docs/vehicle-energy-wind.md) are the parameters of the power models of
:mod:`trajopt.motion.energy` and the battery. A multirotor's defaults are the rotorcraft of Zeng, Xu
& Zhang, "Energy minimization for wireless communication with rotary-wing UAV", IEEE Trans.
Wireless Commun. 18(4), 2019, Table I: a 2.04 kg (20 N) vehicle whose rotors (0.503 m^2 of
disc, 120 m/s tip speed, solidity 0.05, profile drag coefficient 0.012, induced-power
correction 0.1) hover at 168.5 W of propulsion power, with its fuselage drag area
``d0 s A = 0.6 x 0.05 x 0.503 m^2``. The drive (motors and ESCs) turns battery power into
that propulsion power at ``drive_efficiency`` 0.8, so the default hovers at 211 W from a
100 Wh battery, of which 90 % is usable and 20 % is kept in reserve: 72 Wh, about 20 min of
hover, 27 min at the 10 m/s cruise. A fixed wing's power is the parabolic drag polar of its
``wing_area``, ``aspect_ratio``, ``oswald_efficiency`` and ``zero_lift_drag`` (defaults: a 2 kg
survey wing of 0.5 m^2, aspect ratio 8).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, Literal

from ..base.errors import InputError

__all__ = ["RANGES", "Vehicle", "VehicleError", "VEHICLE_KINDS", "G", "ENERGY_KEYS"]

#: Standard gravity (m/s^2), the weight of a vehicle is ``mass * G``.
G = 9.80665

#: The kinds of vehicle ``[vehicle] kind`` accepts.
VEHICLE_KINDS = ("multirotor", "fixed_wing")

VehicleKind = Literal["multirotor", "fixed_wing"]

#: The ``[vehicle]`` keys of the energy and battery models (docs/vehicle-energy-wind.md).
ENERGY_KEYS = ("mass", "battery_wh", "battery_usable", "battery_reserve", "drive_efficiency",
               "air_density", "rotor_disc_area", "rotor_tip_speed", "rotor_solidity",
               "profile_drag_coefficient", "induced_power_factor", "fuselage_drag_area",
               "descent_recovery", "wing_area", "aspect_ratio", "oswald_efficiency",
               "zero_lift_drag")
#: The range (SI) each limit must lie in: wider than any aircraft this models (a survey
#: multirotor to a fast fixed wing), narrow enough that a unit slip (a speed of 1e-9 or 1e9,
#: an acceleration of 1e-6) is refused here, not met hours later as a flight of centuries or
#: a time grid that does not fit in memory (docs/vehicle-and-trajectories.md).
RANGES = {
    "max_speed": (0.05, 343.0),        # m/s: up to the speed of sound
    "cruise_speed": (0.05, 343.0),
    "max_accel": (0.05, 100.0),        # m/s^2: about 10 g
    "max_climb_rate": (0.1, 343.0),    # m/s (the speed profile's programme is measured sound
    "max_descent_rate": (0.1, 343.0),  # down to 0.02 m/s of climb at 10 m/s of cruise)
    "min_speed": (0.0, 343.0),
    "min_turn_radius": (0.0, 100_000.0),   # m
    "tracking_margin": (0.0, 1000.0),      # m
}


class VehicleError(InputError):
    """A vehicle that cannot fly; the one-line message names ``vehicle.<key>`` and the value."""


def _fail(key: str, problem: str, value: Any = ...) -> VehicleError:
    got = "" if value is ... else f", got {value!r}"
    return VehicleError(f"vehicle.{key}: {problem}{got}")


@dataclass(frozen=True)
class Vehicle:
    """Limits of the vehicle flying every leg (all SI).

    ``kind``              ``"multirotor"`` or ``"fixed_wing"``.
    ``max_speed``         m/s, never exceeded along a trajectory (airframe limit).
    ``cruise_speed``      m/s, the speed legs are planned at: the ceiling of the speed profile
                          (:func:`trajopt.motion.timing.time_parametrize`) and the speed an export
                          commands; ``min_speed <= cruise_speed <= max_speed``.
    ``max_accel``         m/s^2, bound on the norm of the total (tangential + normal)
                          acceleration.
    ``max_climb_rate``    m/s, bound on the upward velocity.
    ``max_descent_rate``  m/s, bound on the downward velocity (a positive number).
    ``min_speed``         m/s, 0 for a multirotor; a fixed wing's stall margin (> 0).
    ``min_turn_radius``   m, 0 for a multirotor; a fixed wing's tightest turn (> 0).
    ``tracking_margin``   m of clearance above the planned one that the flown vehicle needs
                          for its tracking error (planning adds it, see
                          docs/vehicle-and-trajectories.md).

    Energy (:mod:`trajopt.motion.energy`, docs/vehicle-energy-wind.md):

    ``mass``                   kg, all up; the weight is ``mass * G``.
    ``battery_wh``             Wh, the battery's nameplate energy.
    ``battery_usable``         fraction of ``battery_wh`` that can be drawn (ageing, cold and
                               the cut-off voltage under load), in (0, 1].
    ``battery_reserve``        fraction of the usable energy that must remain on landing, in
                               [0, 1): the state of charge a flight may not go below.
    ``drive_efficiency``       propulsion power / battery power (motors, ESCs), in (0, 1].
    ``air_density``            kg/m^3 (1.225: sea level, 15 degC).
    ``rotor_disc_area``        m^2, total disc area of the rotors (multirotor).
    ``rotor_tip_speed``        m/s, blade tip speed ``Omega R`` in hover (multirotor).
    ``rotor_solidity``         total blade area / disc area (multirotor).
    ``profile_drag_coefficient``  blade section profile drag coefficient delta (multirotor).
    ``induced_power_factor``   incremental correction k of the induced power (multirotor).
    ``fuselage_drag_area``     m^2, equivalent flat-plate area ``S_FP = d0 s A`` (multirotor).
    ``descent_recovery``       fraction of ``m g |v_z|`` a descent saves (0: none; 1: the
                               potential energy is recovered in full, see trajopt.motion.energy).
    ``wing_area``              m^2 (fixed wing).
    ``aspect_ratio``           span^2 / wing area (fixed wing).
    ``oswald_efficiency``      span efficiency e of the induced drag (fixed wing), in (0, 1].
    ``zero_lift_drag``         zero-lift drag coefficient C_D0 (fixed wing).
    """

    kind: VehicleKind = "multirotor"
    max_speed: float = 12.0
    cruise_speed: float = 10.0
    max_accel: float = 3.0
    max_climb_rate: float = 4.0
    max_descent_rate: float = 3.0
    min_speed: float = 0.0
    min_turn_radius: float = 0.0
    tracking_margin: float = 1.0
    mass: float = 20.0 / G
    battery_wh: float = 100.0
    battery_usable: float = 0.9
    battery_reserve: float = 0.2
    drive_efficiency: float = 0.8
    air_density: float = 1.225
    rotor_disc_area: float = 0.503
    rotor_tip_speed: float = 120.0
    rotor_solidity: float = 0.05
    profile_drag_coefficient: float = 0.012
    induced_power_factor: float = 0.1
    fuselage_drag_area: float = 0.6 * 0.05 * 0.503
    descent_recovery: float = 0.0
    wing_area: float = 0.5
    aspect_ratio: float = 8.0
    oswald_efficiency: float = 0.8
    zero_lift_drag: float = 0.03

    def __post_init__(self) -> None:
        if self.kind not in VEHICLE_KINDS:
            raise _fail("kind", f"unknown kind (use {' or '.join(VEHICLE_KINDS)})", self.kind)
        for f in fields(self):
            if f.name == "kind":
                continue
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise _fail(f.name, "must be a number", v)
            x = float(v)
            if not math.isfinite(x):
                raise _fail(f.name, "must be finite", v)
            object.__setattr__(self, f.name, x)
        for key in ("max_speed", "cruise_speed", "max_accel", "max_climb_rate",
                    "max_descent_rate"):
            if getattr(self, key) <= 0:
                raise _fail(key, "must be positive", getattr(self, key))
        for key in ("min_speed", "min_turn_radius", "tracking_margin",
                    "induced_power_factor"):
            if getattr(self, key) < 0:
                raise _fail(key, "must be >= 0", getattr(self, key))
        for key in ("mass", "battery_wh", "air_density", "rotor_disc_area", "rotor_tip_speed",
                    "rotor_solidity", "profile_drag_coefficient", "fuselage_drag_area",
                    "wing_area", "aspect_ratio", "zero_lift_drag"):
            if getattr(self, key) <= 0:
                raise _fail(key, "must be positive", getattr(self, key))
        for key in ("battery_usable", "drive_efficiency", "oswald_efficiency"):
            if not 0 < getattr(self, key) <= 1:
                raise _fail(key, "must be in (0, 1]", getattr(self, key))
        if not 0 <= self.battery_reserve < 1:
            raise _fail("battery_reserve", "must be in [0, 1)", self.battery_reserve)
        if not 0 <= self.descent_recovery <= 1:
            raise _fail("descent_recovery", "must be in [0, 1]", self.descent_recovery)
        for key, (lo, hi) in RANGES.items():
            x = getattr(self, key)
            if not lo <= x <= hi:
                unit = {"max_accel": "m/s^2", "min_turn_radius": "m",
                        "tracking_margin": "m"}.get(key, "m/s")
                raise _fail(key, f"must lie in [{lo:g}, {hi:g}] {unit} (SI units; is it a "
                            "unit slip?)", x)
        if self.cruise_speed > self.max_speed:
            raise _fail("cruise_speed", f"must not exceed max_speed ({self.max_speed:g})",
                        self.cruise_speed)
        if self.kind == "fixed_wing":
            if self.min_speed <= 0:
                raise _fail("min_speed", "must be positive for a fixed_wing (stall margin)",
                            self.min_speed)
            if self.min_turn_radius <= 0:
                raise _fail("min_turn_radius", "must be positive for a fixed_wing",
                            self.min_turn_radius)
            if self.cruise_speed < self.min_speed:
                raise _fail("cruise_speed", f"must be at least min_speed ({self.min_speed:g})",
                            self.cruise_speed)
        else:
            if self.min_speed != 0:
                raise _fail("min_speed", "must be 0 for a multirotor (it starts and stops at "
                            "rest)", self.min_speed)
            if self.min_turn_radius != 0:
                raise _fail("min_turn_radius", "must be 0 for a multirotor (it turns on the "
                            "spot)", self.min_turn_radius)

    @property
    def fixed_wing(self) -> bool:
        return self.kind == "fixed_wing"

    @property
    def weight(self) -> float:
        """N: ``mass * G``."""
        return self.mass * G

    @property
    def usable_wh(self) -> float:
        """Wh a flight may draw from a full battery down to the reserve:
        ``battery_wh * battery_usable * (1 - battery_reserve)``."""
        return self.battery_wh * self.battery_usable * (1.0 - self.battery_reserve)

    @property
    def max_climb_angle(self) -> float:
        """Steepest climb (rad) a fixed wing can hold at cruise: ``asin(climb / cruise)``.

        For a multirotor this is pi/2 (it climbs vertically)."""
        if not self.fixed_wing:
            return math.pi / 2
        return math.asin(min(1.0, self.max_climb_rate / self.cruise_speed))

    @property
    def max_descent_angle(self) -> float:
        """Steepest descent (rad) of a fixed wing at cruise; pi/2 for a multirotor."""
        if not self.fixed_wing:
            return math.pi / 2
        return math.asin(min(1.0, self.max_descent_rate / self.cruise_speed))

    def to_dict(self) -> dict[str, Any]:
        """The ``[vehicle]`` table, every key present (defaults filled in)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> Vehicle:
        """Validate a ``[vehicle]`` table (missing keys take the defaults); raises
        :class:`VehicleError` naming ``vehicle.<key>`` for unknown keys or bad values."""
        if d is None:
            return cls()
        if not isinstance(d, Mapping):
            raise VehicleError(f"vehicle: must be a table, got {d!r}")
        names = [f.name for f in fields(cls)]
        for k in d:
            if k not in names:
                raise _fail(str(k), f"unknown key (allowed: {', '.join(names)})")
        kind = d.get("kind", "multirotor")
        if not isinstance(kind, str):
            raise _fail("kind", "must be a string", kind)
        return cls(**dict(d))
