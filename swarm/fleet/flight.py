"""Flying the planned trajectories in rotorpy, a multirotor simulator that is not ours.

rotorpy (Folk, Paulos & Kumar, "RotorPy: A Python-based multirotor simulator with
aerodynamics for education and research", arXiv:2306.04485, 2023) integrates the rigid-body
dynamics of a quadrotor with rotor thrust and drag, blade flapping and induced drag, and
ships a geometric SE(3) tracking controller (Lee, Leok & McClamroch, CDC 2010; Mellinger &
Kumar, ICRA 2011) that follows a differentially flat trajectory: position, velocity,
acceleration, jerk and snap, and yaw. :func:`fly` hands one leg's
:class:`trajopt.Trajectory` to that controller as such a flat output (metres: positions
times the scenario's ``scale``), simulates it with one of rotorpy's vehicle parameter sets,
and measures the tracking error and the *simulated* vehicle's clearance above the terrain.
:func:`plot_flight` draws planned against flown paths and speed against time.

rotorpy is an optional dependency (the ``test`` extra); the rest of ``swarm`` never imports
it. See docs/vehicle-and-trajectories.md.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

import numpy as np
from numpy.typing import NDArray

from trajopt.base.errors import InputError
from trajopt.feasibility.environment import Environment
from trajopt.motion.trajectory import Trajectory

__all__ = ["FlatOutput", "FlightResult", "fly", "fly_mission", "plot_flight", "dryden_gusts",
           "scenario_wind", "window", "PARAMETER_SETS"]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]

#: rotorpy vehicle parameter sets :func:`fly` accepts (module of ``rotorpy.vehicles``).
PARAMETER_SETS = ("hummingbird", "crazyflie")


class FlatOutput:
    """A :class:`trajopt.Trajectory` as rotorpy's trajectory object: ``update(t)`` returns the
    flat outputs (x, x_dot, x_ddot, x_dddot, x_ddddot in metres and seconds; yaw held at
    ``yaw``). Before 0 and after the end it holds the end point at rest (hover)."""

    def __init__(self, trajectory: Trajectory, yaw: float = 0.0) -> None:
        self.trajectory = trajectory
        self.scale = trajectory.scale
        self.yaw = float(yaw)

    def update(self, t: float) -> dict[str, Any]:
        tr = self.trajectory
        inside = 0.0 <= t <= tr.duration
        z = np.zeros(3)
        return {
            "x": tr.position(t) * self.scale,
            "x_dot": tr.velocity(t) if inside else z,
            "x_ddot": tr.acceleration(t) if inside else z,
            "x_dddot": tr.jerk(t) if inside else z,
            "x_ddddot": tr.snap(t) if inside else z,
            "yaw": self.yaw,
            "yaw_dot": 0.0,
            "yaw_ddot": 0.0,
        }


def _drag_compensated(qp: dict[str, Any]):
    """rotorpy's ``SE3Control`` with the vehicle's own aerodynamic drag fed forward.

    rotorpy's model drags the vehicle with parasitic drag ``-|v| C_D v`` and rotor drag (the
    H force) ``-sum_i omega_i K v`` (body frame; Faessler, Franchi & Scaramuzza, "Differential
    flatness of quadrotor dynamics subject to rotor drag", IEEE RA-L 3(2), 2018). At 10 m/s
    on the Hummingbird that is ~5 m/s^2, which the PD law of ``SE3Control`` answers only with
    a steady position error. This subclass adds the predicted drag at the measured state to
    the desired acceleration (model-based compensation, as Faessler et al. do); the
    controller law is otherwise rotorpy's own."""
    try:
        from rotorpy.controllers.quadrotor_control import SE3Control
    except ImportError as e:
        raise _no_rotorpy(e) from None
    from scipy.spatial.transform import Rotation

    C = np.diag([qp["c_Dx"], qp["c_Dy"], qp["c_Dz"]])
    K = np.diag([qp["k_d"], qp["k_d"], qp["k_z"]])
    m = qp["mass"]

    class DragCompensatedSE3(SE3Control):
        def update(self, t, state, flat_output):
            R = Rotation.from_quat(state["q"]).as_matrix()
            va = R.T @ (state["v"] - state.get("wind", np.zeros(3)))
            omega = float(np.sum(state.get("rotor_speeds", 0.0)))
            drag_body = -np.linalg.norm(va) * (C @ va) - omega * (K @ va)
            flat = dict(flat_output)
            flat["x_ddot"] = flat_output["x_ddot"] - (R @ drag_body) / m
            return super().update(t, state, flat)

    return DragCompensatedSE3(qp)


@dataclass(frozen=True, eq=False)
class FlightResult:
    """One simulated leg. ``t (N,)`` s; ``planned`` and ``flown (N, 3)`` in scenario units;
    ``speed (N,)`` flown and ``planned_speed (N,)`` in m/s; ``error (N,)`` the distance
    flown - planned in metres, ``max_error`` / ``rms_error`` its maximum and RMS;
    ``min_height`` the lowest flown height above the terrain (scenario units; >= 0 means
    the simulated vehicle never touched the ground) outside the touchdown zones: within
    ``ground_zone`` metres of a leg endpoint that itself lies on the ground (a start on the
    ground, a fire on the terrain surface), where the vehicle takes off or sets down and
    any tracking error dips into the terrain; ``min_height_all`` the same over every sample,
    ``n_below`` the samples under the terrain anywhere; ``min_slack`` the lowest flown
    ``z - Z - margin`` against the scenario's nominal (ramped) clearance; ``exit`` rotorpy's
    exit status, ``time_s`` the wall clock."""

    name: str
    t: Array
    planned: Array
    flown: Array
    speed: Array
    planned_speed: Array
    error: Array
    max_error: float
    rms_error: float
    min_height: float
    min_slack: float
    exit: str
    params: str
    time_s: float
    controller: str = "se3+drag"
    min_height_all: float = float("nan")
    n_below: int = 0

    @property
    def ok(self) -> bool:
        """The flight completed and stayed above the terrain."""
        done = self.exit.startswith("Success") or self.exit.startswith("Timeout")
        return done and bool(np.isfinite(self.max_error)) and self.min_height >= -1e-9

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "max_error_m": self.max_error, "rms_error_m": self.rms_error,
                "min_height": self.min_height, "min_height_all": self.min_height_all,
                "n_below": self.n_below, "min_slack": self.min_slack, "exit": self.exit,
                "params": self.params, "controller": self.controller,
                "duration": float(self.t[-1]) if len(self.t) else 0.0, "time_s": self.time_s}


def _quad_params(name: str) -> dict[str, Any]:
    if name not in ("hummingbird", "crazyflie"):
        raise InputError(f"params: unknown rotorpy parameter set {name!r} "
                         f"(use {', '.join(PARAMETER_SETS)})")
    try:
        if name == "hummingbird":
            from rotorpy.vehicles.hummingbird_params import quad_params
        else:
            from rotorpy.vehicles.crazyflie_params import quad_params
    except ImportError as e:
        raise _no_rotorpy(e) from None
    return dict(quad_params)


def _no_rotorpy(e: ImportError) -> ImportError:
    """The one-line error when the optional simulator is missing."""
    return ImportError(f"swarm.fleet.flight needs rotorpy, which is not installed ({e}): "
                       "pip install rotorpy, or the test extra: pip install -e '.[test]'")


def fly(
    trajectory: Trajectory,
    environment: Environment | None = None,
    params: str = "hummingbird",
    sim_rate: float = 100.0,
    wind: Sequence[float] | Any = (0.0, 0.0, 0.0),
    settle: float = 1.0,
    name: str = "leg",
    controller: str = "se3+drag",
    ground_zone: float = 1.0,
    start: str = "hover",
) -> FlightResult:
    """Simulate ``trajectory`` in rotorpy and measure how it was flown.

    The vehicle (rotorpy's ``params`` set: ``"hummingbird"``, the 0.5 kg AscTec Hummingbird,
    by default) starts hovering at the trajectory's start and is driven by rotorpy's
    ``SE3Control`` at ``sim_rate`` Hz with rotor-speed commands and its aerodynamic model on,
    in ``wind``: a constant vector (m/s, rotorpy's ``ConstantWind``) or any rotorpy wind
    profile, an object whose ``update(t, position)`` returns the wind (m/s) in the world
    frame (e.g. :func:`dryden_gusts`); the run lasts ``duration + settle`` s (hovering at
    the end).
    ``controller="se3+drag"`` (default) feeds the model's drag forward
    (:func:`_drag_compensated`); ``"se3"`` is rotorpy's controller as shipped.
    ``start="planned"`` starts the vehicle in the trajectory's own state at its start (its
    velocity, and the attitude and rotor speeds the controller commands there, in the wind
    at that point), for a stretch cut out of a leg (:func:`window`); ``"hover"`` (default)
    starts it at rest, as a leg from rest to rest does.
    With ``environment``, the flown positions are checked against its terrain (see
    :class:`FlightResult` for the touchdown zones of ``ground_zone`` metres). Positions are
    flown in metres (``trajectory.scale`` per unit).
    """
    try:
        from rotorpy.controllers.quadrotor_control import SE3Control
        from rotorpy.environments import Environment as RotorpyEnvironment
        from rotorpy.vehicles.multirotor import Multirotor
        from rotorpy.wind.default_winds import ConstantWind, NoWind
        from rotorpy.world import World
    except ImportError as e:
        raise _no_rotorpy(e) from None

    qp = _quad_params(params)
    scale = trajectory.scale
    x0 = trajectory.position(0.0) * scale
    hover = float(np.sqrt(qp["mass"] * 9.81 / (qp["num_rotors"] * qp["k_eta"])))
    state0 = {"x": x0, "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]), "w": np.zeros(3),
              "wind": np.zeros(3), "rotor_speeds": np.full(qp["num_rotors"], hover)}
    if hasattr(wind, "update"):
        wind_profile = wind
    else:
        w = np.asarray(wind, float)
        wind_profile = ConstantWind(*w) if np.any(w != 0) else NoWind()
    pts = trajectory.positions * scale
    lo, hi = pts.min(axis=0) - 50.0, pts.max(axis=0) + 50.0
    world = World.empty((lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]))
    if controller == "se3":
        ctrl = SE3Control(qp)
    elif controller == "se3+drag":
        ctrl = _drag_compensated(qp)
    else:
        raise InputError(f"controller: unknown {controller!r} (use 'se3+drag' or 'se3')")
    if start == "planned":  # in the planned state, trimmed by the controller's own command
        flat0 = FlatOutput(trajectory).update(0.0)
        state0["v"] = np.asarray(flat0["x_dot"], float)
        state0["wind"] = np.asarray(_peek_wind(wind_profile, x0), float)
        for _ in range(3):  # attitude and rotor speeds of the command at that state
            cmd = ctrl.update(0.0, state0, flat0)
            state0["q"] = np.asarray(cmd["cmd_q"], float)
            state0["rotor_speeds"] = np.asarray(cmd["cmd_motor_speeds"], float)
    elif start != "hover":
        raise InputError(f"start: unknown {start!r} (use 'hover' or 'planned')")
    vehicle = Multirotor(qp, initial_state=state0)
    sim = RotorpyEnvironment(vehicle=vehicle, controller=ctrl,
                             trajectory=FlatOutput(trajectory), wind_profile=wind_profile,
                             world=world, sim_rate=int(sim_rate))
    t0 = time.perf_counter()
    t_final = trajectory.duration + float(settle)
    sim.run(t_final=t_final, terminate=False, plot=False, animate_bool=False, verbose=False)
    res = sim.result
    # rotorpy records one step past t_final: the samples up to t_final only (a window cut
    # out of a leg ends in motion, where the flat output switches to holding its end)
    keep = np.asarray(res["time"], float) <= t_final + 1e-9
    t = np.asarray(res["time"], float)[keep]
    flown_m = np.asarray(res["state"]["x"], float)[keep]
    planned_m = np.asarray(res["flat"]["x"], float)[keep]
    err = np.linalg.norm(flown_m - planned_m, axis=1)
    flown = flown_m / scale
    planned = planned_m / scale
    min_height = min_slack = min_all = float("nan")
    n_below = 0
    if environment is not None:
        ground = environment.terrain.height(flown[:, 0], flown[:, 1])
        height = flown[:, 2] - ground
        zone = np.zeros(len(flown), bool)
        r = float(ground_zone) / scale
        for p in (trajectory.start, trajectory.end):
            if p[2] - float(environment.terrain.height(p[0], p[1])) < r:
                zone |= np.linalg.norm(flown - p, axis=1) < r
        min_all = float(height.min())
        n_below = int((height < -1e-9).sum())
        min_height = float(height[~zone].min()) if (~zone).any() else min_all
        slack = environment.clearance_of(flown, trajectory.start, trajectory.end)
        min_slack = float(slack.min())
    return FlightResult(
        name=name, t=t, planned=planned, flown=flown,
        speed=np.linalg.norm(np.asarray(res["state"]["v"], float)[keep], axis=1),
        planned_speed=np.linalg.norm(np.asarray(res["flat"]["x_dot"], float)[keep], axis=1),
        error=err, max_error=float(err.max()), rms_error=float(np.sqrt((err**2).mean())),
        min_height=min_height, min_slack=min_slack, exit=str(res["exit"].value),
        params=params, time_s=time.perf_counter() - t0, controller=controller,
        min_height_all=min_all, n_below=n_below,
    )


def _peek_wind(profile: Any, position: Array) -> Array:
    """The wind ``profile`` gives at ``position`` now, without advancing its gusts."""
    if isinstance(profile, _ScenarioWind):
        return profile.steady(position)
    if isinstance(profile, _WindProfile):
        m = profile.model
        return np.array([m.wx_nominal, m.wy_nominal, m.wz_nominal], float)
    return np.asarray(profile.update(0.0, position), float)


def window(trajectory: Trajectory, t0: float, t1: float) -> Trajectory:
    """The stretch ``[t0, t1]`` (s) of ``trajectory`` as a trajectory of its own (times from
    0): its knots inside plus the two ends, evaluated exactly (the quintic Hermite pieces
    between them are the same curve). Fly it with ``fly(..., start="planned")``, and with
    ``settle=0`` if it ends in motion (after its end the flat output holds the end point at
    rest, which a vehicle still moving cannot track)."""
    t0, t1 = max(0.0, float(t0)), min(trajectory.duration, float(t1))
    if not t1 > t0:
        raise InputError(f"window: need 0 <= t0 < t1 <= duration, got [{t0:g}, {t1:g}]")
    inside = trajectory.times[(trajectory.times > t0) & (trajectory.times < t1)]
    t = np.concatenate([[t0], inside, [t1]])
    return Trajectory(t - t0, trajectory.position(t), trajectory.velocity(t),
                      trajectory.acceleration(t), trajectory.scale)


class _WindProfile:
    """rotorpy's wind-profile interface around its numpy Dryden model: ``update(t, position)``
    advances the gust filters by one simulator step ``dt`` and returns the wind (m/s).

    rotorpy's gust filters draw from numpy's legacy global random state; each update runs
    them on this profile's own state (from ``seed``) and puts the global one back, so a
    flight is reproducible and nothing else's random numbers change."""

    def __init__(self, model: Any, dt: float, seed: int) -> None:
        self.model = model
        self.dt = float(dt)
        self._state = np.random.RandomState(seed).get_state()  # noqa: NPY002 (rotorpy's API)

    def update(self, t: float, position: Array) -> Array:
        saved = np.random.get_state()  # noqa: NPY002
        np.random.set_state(self._state)  # noqa: NPY002
        try:
            return np.asarray(self.model.getWind(self.dt), float)
        finally:
            self._state = np.random.get_state()  # noqa: NPY002
            np.random.set_state(saved)  # noqa: NPY002


def dryden_gusts(mean: Sequence[float], sigma: Sequence[float] | None = None,
                 altitude: float = 10.0, sim_rate: float = 100.0, seed: int = 0):
    """A constant ``mean`` wind (m/s, world frame) plus rotorpy's Dryden gusts, as a wind
    profile for :func:`fly`.

    rotorpy's ``DrydenWind`` (``rotorpy.wind.dryden_utils``) filters white noise through the
    Dryden transfer functions with the MIL-F-8785C low-altitude length scales at
    ``altitude`` (m). ``sigma`` (m/s per axis) defaults to MIL-F-8785C's low-altitude
    intensities for a mean wind ``W`` at 20 ft: ``sigma_w = 0.1 W`` and ``sigma_u = sigma_v
    = sigma_w / (0.177 + 0.000823 h_ft)^0.4``. ``seed`` makes the gusts reproducible
    (:class:`_WindProfile`).

    ``sigma`` is the standard deviation the gusts have. rotorpy's filters are driven by
    uniform noise on [-1, 1] (variance 1/3) per step, not by white noise of unit spectral
    density (variance pi / dt per step for the one-sided spectrum in rad/s that the Dryden
    forms assume), so as shipped they give about ``sigma sqrt(dt / (3 pi))``: 0.035 m/s for
    ``sigma = 1`` at 100 Hz. The intensities are therefore handed to rotorpy multiplied by
    ``sqrt(3 pi / dt)`` (tests/test_flight.py measures the result).

    rotorpy 3.0's ``dryden_utils`` imports torch at its top for its batched classes only;
    without torch installed, it is imported here with an empty stand-in module, which is
    removed again at once (the numpy classes used here never touch it).
    """
    import sys
    import types

    try:
        import torch  # noqa: F401
        stub = None
    except ImportError:
        stub = types.ModuleType("torch")
        sys.modules["torch"] = stub
    try:
        from rotorpy.wind.dryden_utils import DrydenWind
    except ImportError as e:
        raise _no_rotorpy(e) from None
    finally:
        if stub is not None and sys.modules.get("torch") is stub:
            del sys.modules["torch"]
    m = np.asarray(mean, float).reshape(3)
    if sigma is None:
        h_ft = 3.281 * float(altitude)
        sw = 0.1 * float(np.linalg.norm(m[:2]))
        su = sw / (0.177 + 0.000823 * h_ft) ** 0.4
        sigma = (su, su, sw)
    s = np.asarray(sigma, float).reshape(3)
    dt = 1.0 / float(sim_rate)
    s_in = s * math.sqrt(3.0 * math.pi / dt)
    return _WindProfile(DrydenWind(*m, *s_in, altitude=float(altitude)), dt, int(seed))


class _ScenarioWind:
    """rotorpy's wind-profile interface for a scenario's ``[wind]``: at each step the
    :class:`trajopt.motion.wind.Wind` at the vehicle's position (its profile at the height above
    the scenario's terrain) plus, when given, the zero-mean part of a Dryden gust model."""

    def __init__(self, scenario: Any, gusts: Any = None, mean: Array | None = None) -> None:
        self.wind = scenario.wind
        self.height = scenario.terrain.height
        self.scale = float(scenario.scale)
        self.gusts = gusts
        self.mean = np.zeros(3) if mean is None else np.asarray(mean, float)

    def steady(self, position: Array) -> Array:
        """The scenario's steady wind at ``position`` (m), without the gusts."""
        q = np.asarray(position, float) / self.scale
        return self.wind.velocity(q, float(np.asarray(self.height(q[0], q[1]))), self.scale)

    def update(self, t: float, position: Array) -> Array:
        w = self.steady(position)
        if self.gusts is not None:
            w = w + self.gusts.update(t, position) - self.mean
        return w


def scenario_wind(scenario: Any, gusts: bool = True, altitude: float = 10.0,
                  sim_rate: float = 100.0, seed: int = 0) -> Any:
    """The scenario's ``[wind]`` as a wind profile for :func:`fly` (m/s, world frame), with
    rotorpy's Dryden gusts (:func:`dryden_gusts`: MIL-F-8785C intensities of the wind at
    ``altitude`` m, ``seed``) added when ``gusts``; the planner timed the legs in the same
    wind (docs/vehicle-energy-wind.md)."""
    mean = scenario.wind.velocity([0.0, 0.0, float(altitude)])
    g = dryden_gusts(mean, altitude=altitude, sim_rate=sim_rate, seed=seed) if gusts and \
        not scenario.wind.calm else None
    return _ScenarioWind(scenario, g, mean)


def fly_mission(mission: Any, params: str = "hummingbird", **kw: Any) -> list[FlightResult]:
    """:func:`fly` every timed leg of a :class:`swarm.strategy.missionfile.MissionResult`, checking
    the flown positions against the scenario's terrain and nominal clearance."""
    env = mission.scenario.environment
    out = []
    for leg in mission.legs:
        if leg.trajectory is None:
            raise InputError(f"leg {leg.source} -> {leg.target}: has no trajectory "
                             "(plan the mission with timing=True)")
        out.append(fly(leg.trajectory, env, params=params,
                       name=f"{leg.source}->{leg.target}", **kw))
    return out


def plot_flight(flights: Sequence[FlightResult], path: str | FilePath | None = None,
                environment: Environment | None = None, units: str = "m"):
    """Planned against flown: top view (with the terrain's contours when ``environment`` is
    given), height over time, speed over time and tracking error over time, one colour
    per leg, legs laid end to end in time. Saves to ``path`` (PNG) if given; returns the
    matplotlib figure."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(13, 9))
    ax_xy, ax_z, ax_v, ax_e = axes.ravel()
    if environment is not None:
        ws = environment.workspace
        gx = np.linspace(ws.lower[0], ws.upper[0], 200)
        gy = np.linspace(ws.lower[1], ws.upper[1], 200)
        X, Y = np.meshgrid(gx, gy)
        ax_xy.contour(X, Y, environment.terrain.height(X, Y), levels=12, colors="0.75",
                      linewidths=0.6)
    offset = 0.0
    colours = plt.cm.tab10(np.linspace(0, 1, 10))
    for i, f in enumerate(flights):
        c = colours[i % 10]
        tt = f.t + offset
        ax_xy.plot(f.planned[:, 0], f.planned[:, 1], "--", color=c, lw=1.2)
        ax_xy.plot(f.flown[:, 0], f.flown[:, 1], "-", color=c, lw=0.9, alpha=0.8,
                   label=f"{f.name} (max err {f.max_error:.2f} m)")
        ax_z.plot(tt, f.planned[:, 2], "--", color=c, lw=1.2)
        ax_z.plot(tt, f.flown[:, 2], "-", color=c, lw=0.9, alpha=0.8)
        if environment is not None:
            ax_z.plot(tt, environment.terrain.height(f.flown[:, 0], f.flown[:, 1]), ":",
                      color="0.4", lw=0.8)
        ax_v.plot(tt, f.planned_speed, "--", color=c, lw=1.2)
        ax_v.plot(tt, f.speed, "-", color=c, lw=0.9, alpha=0.8)
        ax_e.plot(tt, f.error, "-", color=c, lw=0.9)
        offset = tt[-1]
    ax_xy.set(xlabel=f"x [{units}]", ylabel=f"y [{units}]",
              title="top view: planned (dashed) and flown (solid)")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.legend(fontsize=7, loc="best")
    ax_z.set(xlabel="time [s]", ylabel=f"z [{units}]",
             title="height: planned --, flown -, ground under the vehicle :")
    ax_v.set(xlabel="time [s]", ylabel="speed [m/s]",
             title="speed: planned (dashed) and flown (solid)")
    ax_e.set(xlabel="time [s]", ylabel="|flown - planned| [m]", title="tracking error")
    params = flights[0].params if flights else ""
    fig.suptitle(f"trajectories flown in rotorpy ({params}, SE(3) controller)")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig
