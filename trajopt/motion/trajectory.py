"""Timed trajectories: position, velocity, acceleration and jerk of a leg at any time t.

A :class:`Trajectory` is a piecewise quintic Hermite curve in time through knots ``t_k`` at
which position, velocity and acceleration are given: on each interval the unique quintic
matching ``(p, v, a)`` at both ends. The curve is therefore C^2 in position (continuous
acceleration), the smoothness a differential-flatness controller (e.g. Mellinger & Kumar's
SE(3) controller, which rotorpy implements) needs; its jerk and snap exist piecewise.

Units follow docs/vehicle-and-trajectories.md: positions are in the scenario's length units,
times in seconds, velocity / acceleration / jerk in SI (m/s, m/s^2, m/s^3), converted with
``scale`` (metres per unit). :meth:`Trajectory.to_dict` writes the knots as ``mission.json``'s
``legs[i].trajectory`` and :meth:`Trajectory.from_dict` rebuilds the very same curve.

:func:`check_limits` is the independent check of a vehicle's limits: it takes nothing but
sampled times and positions (e.g. read back from ``mission.json``) and differentiates them by
finite differences; :meth:`Trajectory.check` applies it to a fine resampling.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PPoly

from ..base.errors import InputError
from .vehicle import Vehicle

__all__ = ["Trajectory", "LimitReport", "check_limits", "TrajectoryError", "LIMIT_RTOL"]

Array = NDArray[np.float64]

#: Relative tolerance of :func:`check_limits` (finite differences and the solver's own 1e-6).
LIMIT_RTOL = 1e-3
#: Shortest and longest interval between knots (s): beyond them the quintic's ``h^5``
#: underflows or overflows (the coefficients turn to inf or to a curve that misses its
#: end knot).
MIN_INTERVAL, MAX_INTERVAL = 1e-12, 1e9


class TrajectoryError(InputError):
    """Knots that do not make a trajectory; the message names the field and the value."""


def _quintic_coefficients(t: Array, p: Array, v: Array, a: Array) -> Array:
    """PPoly coefficients ``(6, K - 1, 3)`` of the quintic Hermite interpolant of ``(p, v, a)``
    given at knots ``t (K,)`` (``p, v, a`` in consistent units, ``(K, 3)``)."""
    h = np.diff(t)[:, None]
    p0, p1, v0, v1, a0, a1 = p[:-1], p[1:], v[:-1], v[1:], a[:-1], a[1:]
    d = p1 - p0 - v0 * h - 0.5 * a0 * h * h
    dv = v1 - v0 - a0 * h
    da = a1 - a0
    c3 = (10.0 * d - 4.0 * dv * h + 0.5 * da * h * h) / h**3
    c4 = (-15.0 * d + 7.0 * dv * h - da * h * h) / h**4
    c5 = (6.0 * d - 3.0 * dv * h + 0.5 * da * h * h) / h**5
    return np.stack([c5, c4, c3, 0.5 * a0, v0, p0])


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A leg flown in time: knots ``times (K,)`` [s], ``positions (K, 3)`` [scenario units],
    ``velocities (K, 3)`` [m/s], ``accelerations (K, 3)`` [m/s^2]; ``scale`` m per unit.

    ``position(t)``, ``velocity(t)``, ``acceleration(t)``, ``jerk(t)`` and ``snap(t)`` take a
    scalar or an array of times and return ``(..., 3)``; times outside ``[0, duration]`` are
    clamped to the ends. ``solver`` is the time-parametrisation's result
    (:class:`trajopt.motion.timing.TimingResult`) when the trajectory was computed here, else None.
    """

    times: Array
    positions: Array
    velocities: Array
    accelerations: Array
    scale: float = 1.0
    solver: Any = None

    def __post_init__(self) -> None:
        t = np.asarray(self.times, float).reshape(-1)
        arrays = {}
        for name in ("positions", "velocities", "accelerations"):
            a = np.asarray(getattr(self, name), float)
            if a.ndim != 2 or a.shape != (len(t), 3):
                raise TrajectoryError(f"trajectory.{name}: need shape ({len(t)}, 3) to match "
                                      f"the times, got {a.shape}")
            arrays[name] = a
        if len(t) < 1:
            raise TrajectoryError("trajectory.t: need at least one time")
        if not (np.all(np.isfinite(t)) and all(np.all(np.isfinite(a)) for a in arrays.values())):
            raise TrajectoryError("trajectory: times and states must be finite (NaN/inf found)")
        if abs(t[0]) > 1e-9:
            raise TrajectoryError(f"trajectory.t: must start at 0, got {t[0]!r}")
        if len(t) > 1 and not np.all(np.diff(t) > 0):
            raise TrajectoryError("trajectory.t: times must be strictly increasing")
        if len(t) > 1:
            h = np.diff(t)
            if h.min() < MIN_INTERVAL or h.max() > MAX_INTERVAL:
                raise TrajectoryError(
                    f"trajectory.t: knot intervals must lie in [{MIN_INTERVAL:g}, "
                    f"{MAX_INTERVAL:g}] s (the quintic's h^5 overflows beyond), got "
                    f"{h.min():.3g} to {h.max():.3g}")
        scale = float(self.scale)
        if not (math.isfinite(scale) and scale > 0):
            raise TrajectoryError(f"trajectory.scale: must be positive, got {self.scale!r}")
        t = t - t[0]
        for a in (t, *arrays.values()):
            a.setflags(write=False)
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "scale", scale)
        for name, a in arrays.items():
            object.__setattr__(self, name, a)
        if len(t) >= 2:
            with np.errstate(over="ignore", invalid="ignore"):
                c = _quintic_coefficients(t, arrays["positions"], arrays["velocities"] / scale,
                                          arrays["accelerations"] / scale)
            if not np.all(np.isfinite(c)):
                raise TrajectoryError("trajectory: the knots' states make the quintic between "
                                      "them overflow (NaN/inf coefficients)")
            pp = PPoly(c, t, extrapolate=False)
            object.__setattr__(self, "_pp", [pp] + [pp.derivative(k) for k in range(1, 5)])
        else:
            object.__setattr__(self, "_pp", None)

    # -- evaluation -------------------------------------------------------------------------
    @property
    def duration(self) -> float:
        """Seconds from the first knot to the last."""
        return float(self.times[-1])

    @property
    def start(self) -> Array:
        return self.positions[0]

    @property
    def end(self) -> Array:
        return self.positions[-1]

    def _eval(self, t: ArrayLike, order: int) -> Array:
        tt = np.asarray(t, float)
        if self._pp is None:
            base = self.positions[0] if order == 0 else np.zeros(3)
            return np.broadcast_to(base, tt.shape + (3,)).copy()
        tc = np.clip(tt, 0.0, self.duration)
        out = self._pp[order](tc.reshape(-1)).reshape(tt.shape + (3,))
        return out if order == 0 else out * self.scale

    def position(self, t: ArrayLike) -> Array:
        """Position (scenario units) at times ``t``: ``(..., 3)``."""
        return self._eval(t, 0)

    def velocity(self, t: ArrayLike) -> Array:
        """Velocity (m/s) at times ``t``: ``(..., 3)``."""
        return self._eval(t, 1)

    def acceleration(self, t: ArrayLike) -> Array:
        """Acceleration (m/s^2) at times ``t``: ``(..., 3)``."""
        return self._eval(t, 2)

    def jerk(self, t: ArrayLike) -> Array:
        """Jerk (m/s^3) at times ``t``: ``(..., 3)`` (piecewise; one-sided at the knots)."""
        return self._eval(t, 3)

    def snap(self, t: ArrayLike) -> Array:
        """Snap (m/s^4) at times ``t``: ``(..., 3)`` (piecewise; one-sided at the knots)."""
        return self._eval(t, 4)

    def speed(self, t: ArrayLike) -> Array:
        """Speed |v| (m/s) at times ``t``: ``(...)``."""
        return np.linalg.norm(self.velocity(t), axis=-1)

    def sample(self, dt: float) -> Array:
        """Uniform times ``0, dt, ..., duration`` (the last one exactly ``duration``)."""
        if not (dt > 0 and math.isfinite(dt)):
            raise TrajectoryError(f"dt: must be a positive number, got {dt!r}")
        n = max(int(math.ceil(self.duration / dt)), 1)
        return np.linspace(0.0, self.duration, n + 1)

    def length(self) -> float:
        """Arc length in scenario units (sum of chords between the knots)."""
        return float(np.linalg.norm(np.diff(self.positions, axis=0), axis=1).sum())

    # -- checks -----------------------------------------------------------------------------
    def check(self, vehicle: Vehicle, dt: float | None = None, speed: float | None = None,
              rtol: float = LIMIT_RTOL, wind: Any = None, terrain: Any = None) -> LimitReport:
        """:func:`check_limits` on a uniform resampling ``dt`` apart (default: a thousandth
        of the duration, at most 0.01 s) of this trajectory's positions; ``wind`` and
        ``terrain`` as there (the airspeed is checked)."""
        if dt is None:
            dt = min(0.01, self.duration / 1000) if self.duration > 0 else 0.01
        t = self.sample(dt)
        return check_limits(t, self.position(t), vehicle, self.scale, speed=speed, rtol=rtol,
                            wind=wind, terrain=terrain)

    # -- serialisation ----------------------------------------------------------------------
    def to_dict(self, scale: float | None = None) -> dict[str, Any]:
        """``{"duration", "t", "position", "velocity", "acceleration"}`` (docs/mission-json.md's
        ``legs[i].trajectory``): the knots, position in scenario units, the rest SI.
        ``scale``, if given, must be this trajectory's."""
        if scale is not None and not math.isclose(float(scale), self.scale):
            raise TrajectoryError(f"scale: this trajectory was built with scale {self.scale}, "
                                  f"got {scale!r}")
        d: dict[str, Any] = {
            "duration": self.duration,
            "t": self.times.tolist(),
            "position": self.positions.tolist(),
            "velocity": self.velocities.tolist(),
            "acceleration": self.accelerations.tolist(),
        }
        if self.solver is not None:
            d["timing"] = self.solver.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], scale: float = 1.0) -> Trajectory:
        """The trajectory of a ``legs[i].trajectory`` mapping (``scale`` m per unit)."""
        for key in ("t", "position", "velocity", "acceleration"):
            if key not in d:
                raise TrajectoryError(f"trajectory.{key}: is required")
        try:
            t = np.asarray(d["t"], float)
            arrs = [np.asarray(d[k], float).reshape(-1, 3)
                    for k in ("position", "velocity", "acceleration")]
        except (TypeError, ValueError) as e:
            raise TrajectoryError(f"trajectory: not arrays of numbers: {e}") from None
        return cls(t, *arrs, scale=scale)


@dataclass(frozen=True)
class LimitReport:
    """What :func:`check_limits` measured (SI) and its verdict.

    ``max_speed``, ``min_speed`` (over the interior samples; airspeeds when checked in a
    wind), ``max_accel`` (norm), ``max_climb`` (largest upward velocity), ``max_descent``
    (largest downward velocity, as a positive number), ``max_jerk``; ``violations`` lists the
    limits exceeded, e.g. ``["max_accel 3.2 > 3"]``; ``ok`` is True when there are none;
    ``max_ground_speed`` the largest speed over the ground (equal to ``max_speed`` in still
    air).
    """

    ok: bool
    max_speed: float
    min_speed: float
    max_accel: float
    max_climb: float
    max_descent: float
    max_jerk: float
    n_samples: int
    violations: tuple[str, ...] = ()
    max_ground_speed: float | None = None

    def to_dict(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["violations"] = list(self.violations)
        return d

    def summary(self) -> str:
        head = "within limits" if self.ok else "LIMITS EXCEEDED: " + "; ".join(self.violations)
        return (f"{head} (speed <= {self.max_speed:.2f} m/s, |a| <= {self.max_accel:.2f} "
                f"m/s^2, climb {self.max_climb:.2f}, descent {self.max_descent:.2f} m/s)")


def _fd_derivatives(t: Array, p: Array) -> tuple[Array, Array, Array]:
    """Velocity at the samples, acceleration at the interior samples and jerk between them,
    by the three-point finite-difference formulas on non-uniform times."""
    h = np.diff(t)
    dp = np.diff(p, axis=0) / h[:, None]          # mid-interval velocities
    v = np.empty_like(p)
    v[1:-1] = (dp[:-1] * h[1:, None] + dp[1:] * h[:-1, None]) / (h[:-1] + h[1:])[:, None]
    v[0], v[-1] = dp[0], dp[-1]
    a = 2.0 * (dp[1:] - dp[:-1]) / (h[:-1] + h[1:])[:, None]
    j = np.diff(a, axis=0) / np.diff(t[1:-1])[:, None] if len(a) > 1 else a[:0]
    return v, a, j


def check_limits(
    t: ArrayLike, position: ArrayLike, vehicle: Vehicle, scale: float = 1.0,
    speed: float | None = None, rtol: float = LIMIT_RTOL, wind: Any = None,
    terrain: Any = None,
) -> LimitReport:
    """Independent finite-difference check of sampled positions against a vehicle's limits.

    ``t (K,)`` seconds, strictly increasing; ``position (K, 3)`` in scenario units (``scale``
    metres per unit). Velocity is the central difference, acceleration the second difference
    (three-point, non-uniform spacing), both in SI. Checked: speed <= ``speed`` (default
    ``vehicle.max_speed``), |a| <= ``max_accel``, upward velocity <= ``max_climb_rate``,
    downward <= ``max_descent_rate``, and for a fixed wing speed >= ``min_speed``, each with
    relative tolerance ``rtol``. Knows nothing of how the trajectory was made.

    With ``wind`` (a :class:`trajopt.motion.wind.Wind`) the speeds checked are the airspeeds: the
    finite-difference ground velocity minus the wind at each sampled position, over the
    ground ``terrain(x, y)`` (scenario units; None: z = 0). Climb and descent are the
    vertical ground velocity (the wind is horizontal).
    """
    tt = np.asarray(t, float).reshape(-1)
    p = np.asarray(position, float).reshape(-1, 3) * float(scale)
    if len(tt) != len(p):
        raise TrajectoryError(f"position: need one row per time ({len(tt)}), got {len(p)}")
    if len(tt) < 3:
        z = 0.0
        return LimitReport(True, z, z, z, z, z, z, len(tt))
    if not np.all(np.diff(tt) > 0):
        raise TrajectoryError("t: times must be strictly increasing")
    v, a, j = _fd_derivatives(tt, p)
    ground_speed = float(np.linalg.norm(v, axis=1).max())
    if wind is not None and not wind.calm:
        q = p / float(scale)
        h = 0.0 if terrain is None else np.asarray(terrain(q[:, 0], q[:, 1]), float)
        v = v - wind.velocity(q, h, scale)
    sp = np.linalg.norm(v, axis=1)
    acc = np.linalg.norm(a, axis=1)
    rep = dict(
        max_speed=float(sp.max()),
        min_speed=float(sp[1:-1].min()),
        max_accel=float(acc.max()),
        max_climb=float(max(v[:, 2].max(), 0.0)),
        max_descent=float(max(-v[:, 2].min(), 0.0)),
        max_jerk=float(np.linalg.norm(j, axis=1).max()) if len(j) else 0.0,
    )
    vmax = vehicle.max_speed if speed is None else float(speed)
    bad = []
    for key, limit in (("max_speed", vmax), ("max_accel", vehicle.max_accel),
                       ("max_climb", vehicle.max_climb_rate),
                       ("max_descent", vehicle.max_descent_rate)):
        if rep[key] > limit * (1 + rtol):
            bad.append(f"{key} {rep[key]:.4g} > {limit:g}")
    if vehicle.fixed_wing and rep["min_speed"] < vehicle.min_speed * (1 - rtol):
        bad.append(f"min_speed {rep['min_speed']:.4g} < {vehicle.min_speed:g}")
    return LimitReport(ok=not bad, n_samples=len(tt), violations=tuple(bad),
                       max_ground_speed=ground_speed, **rep)
