"""Fire assessment (Eqs. 14-16): area A_f, severity S_f and control value F_contrl of each fire.

The paper measures a fire by "a series of height projections on the horizontal plane":

    A_f = sum_{(x_i, y_i) in R} Z(x_i, y_i)        (Eq. 14, fire area)
    S_f = max_{(x_i, y_i) in R} Z(x_i, y_i)        (Eq. 15, fire severity)
    F_contrl = A_f * S_f                           (Eq. 16, fire control value)

Three definitions of Z and R are offered (``method=``):

``"grid"`` (Table 3; the default on Gaussian-hill terrains)
    Z is the fire's own mountain term ``h_i exp(-((x-x_i)/xs_i)^2 - ((y-y_i)/ys_i)^2)`` of
    Eq. 1 and R the workspace's grid with spacing ``step`` (1 unit: the integer grid
    0..100 x 0..100 of the paper). ``A_f = round(step^2 * sum)``, ``S_f`` = the grid maximum
    (= h_i when the centre is a grid node), ``F = A_f * S_f``. This reproduces Table 3 exactly
    for ``yan2024`` (``docs/architecture.md``). The mountain is the fire's ``hill`` when the
    scenario names it, else the hill whose term is largest at the fire's (x, y).
``"integral"``
    The continuum limit of ``"grid"``: A_f is the exact integral of the mountain term over
    the workspace rectangle (a product of two erf differences), S_f the term's maximum over
    the rectangle; nothing rounded. For yan2024 it is within 0.2 % of Table 3 (the grid sum
    counts the boundary nodes in full, which matters for F5, 1.7 spreads from y = 100).
``"region"`` (the default on heightmaps or terrains without hills)
    Eq. 14-15 read literally with a region R around the fire (:class:`Region`): the nodes of
    a ``step`` grid (anchored at the workspace's lower corner) that lie inside the workspace
    and within ``radius`` of the fire's (x, y) (a disc, or a square of half-side ``radius``),
    with Z the terrain height above a ``datum`` (by default the lowest ground in R, so a DEM's
    elevation above sea level does not count as fire). ``A_f = step^2 * sum``, not rounded.
    The grid is coarsened (by a whole factor, so it stays anchored) when R would hold more
    than :data:`MAX_REGION_NODES` nodes (a 6 km disc on a 1 m DEM), and refined when it would
    hold none (a workspace a few units wide); the step used is recorded.

Ground shared by several fires is counted once (``split=True``, the default; see
``docs/architecture.md``, "Fire assessment"). Several fires on one mountain share its A_f
equally: each gets ``A_f / k`` for the k fires tied to that hill (``shared = k``), so the
hill weighs in the allocation of Eq. 12 as much as it would with one fire, and S_f stays the
mountain's maximum. With the region method a grid node inside the regions of k fires counts
``Z / k`` to each. Table 3 (one fire per hill) is unchanged. ``split=False`` gives every
fire the whole of its hill or region.

:func:`identify` is the paper's ABC mechanism made concrete: member UAVs (onlooker bees)
sample the fire's height field with the bee colony of :mod:`swarm.optimisers.abc` to find S_f (its
maximum) and estimate A_f from their samples, to be compared with :func:`assess`.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.special import erf

from trajopt.base.errors import InputError
from trajopt.terrains.terrain import GaussianHills, terrain_ground

from ..optimisers.abc import ABCParams
from ..optimisers.abc import minimize as abc_minimize
from ..scenarios.scenario import Fire, Scenario

__all__ = [
    "FireAssessment",
    "FireError",
    "FireIdentification",
    "MAX_REGION_NODES",
    "METHODS",
    "Region",
    "assess",
    "assess_all",
    "fire_hill",
    "identify",
]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]

#: The assessment methods of :func:`assess` (``"auto"`` picks one of them).
METHODS = ("grid", "integral", "region")
#: Most grid nodes one fire's region R is sampled at (the step is coarsened beyond).
MAX_REGION_NODES = 250_000
#: Most nodes of the grid method's workspace grid; beyond, the sum is taken over the hill's
#: window (centre +- 8 spreads), coarsened if even that is larger.
MAX_GRID_NODES = 4_000_000


class FireError(InputError):
    """Bad input to fire assessment; the message names the argument and the value."""


@dataclass(frozen=True)
class Region:
    """The region R of Eqs. 14-15 for ``method="region"``.

    ``radius`` in length units (``None``: 10 % of the workspace's smaller horizontal side);
    ``shape`` ``"disc"`` or ``"square"`` (half-side ``radius``); ``step`` the grid spacing
    (the grid is anchored at the workspace's lower corner, so step 1 on an integer workspace
    is the paper's integer grid); ``datum`` the zero of Z: ``"min"`` (lowest ground in R),
    ``"zero"`` (Z as it is, Eq. 14 literally) or a number.
    """

    radius: float | None = None
    shape: str = "disc"
    step: float = 1.0
    datum: str | float = "min"

    def __post_init__(self) -> None:
        if self.radius is not None and not (math.isfinite(self.radius) and self.radius > 0):
            raise FireError(f"region.radius: must be a finite number > 0, got {self.radius}")
        if self.shape not in ("disc", "square"):
            raise FireError(f"region.shape: must be 'disc' or 'square', got {self.shape!r}")
        if not (math.isfinite(self.step) and self.step > 0):
            raise FireError(f"region.step: must be a finite number > 0, got {self.step}")
        if isinstance(self.datum, str):
            if self.datum not in ("min", "zero"):
                raise FireError(f"region.datum: must be 'min', 'zero' or a number, got "
                                f"{self.datum!r}")
        elif isinstance(self.datum, bool) or not math.isfinite(float(self.datum)):
            raise FireError(f"region.datum: must be 'min', 'zero' or a number, got "
                            f"{self.datum!r}")

    def resolved_radius(self, scenario: Scenario) -> float:
        if self.radius is not None:
            return float(self.radius)
        span = scenario.workspace.span
        return 0.1 * float(min(span[0], span[1]))

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Region:
        return cls(**dict(d))


@dataclass(frozen=True)
class FireAssessment:
    """One fire's Eqs. 14-16: ``area`` A_f, ``severity`` S_f, ``control`` F = A_f * S_f.

    ``hill`` is the mountain the fire is tied to (``None`` for the region method);
    ``method`` one of :data:`METHODS`; ``area_raw`` the unrounded sum (or integral);
    ``nodes`` the number of grid nodes summed (0 for the integral); ``step`` the grid
    spacing; ``region`` the :class:`Region` used (region method only); ``peak`` the (x, y)
    where the severity is reached; ``shared`` how many fires share this fire's hill (grid
    and integral methods: A_f is the hill's divided by it; 1 for the region method, whose
    overlaps are split node by node).
    """

    name: str
    position: tuple[float, float, float]
    hill: int | None
    area: float
    severity: float
    control: float
    method: str
    area_raw: float
    nodes: int
    step: float
    peak: tuple[float, float]
    region: Region | None = None
    shared: int = 1

    def to_dict(self) -> dict[str, Any]:
        """The fire's entry of ``mission.json`` (``docs/mission-json.md``), plus how it was
        measured."""
        return {
            "name": self.name,
            "hill": self.hill,
            "area": _num(self.area),
            "severity": _num(self.severity),
            "control": _num(self.control),
            "method": self.method,
            "position": list(self.position),
            "area_raw": self.area_raw,
            "nodes": self.nodes,
            "step": self.step,
            "peak": list(self.peak),
            "region": None if self.region is None else self.region.to_dict(),
            "shared": self.shared,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FireAssessment:
        reg = d.get("region")
        return cls(
            name=str(d["name"]),
            position=tuple(float(v) for v in d["position"]),  # type: ignore[arg-type]
            hill=None if d.get("hill") is None else int(d["hill"]),
            area=float(d["area"]),
            severity=float(d["severity"]),
            control=float(d["control"]),
            method=str(d["method"]),
            area_raw=float(d.get("area_raw", d["area"])),
            nodes=int(d.get("nodes", 0)),
            step=float(d.get("step", 1.0)),
            peak=tuple(float(v) for v in d.get("peak", d["position"][:2])),  # type: ignore
            region=None if reg is None else Region.from_dict(reg),
            shared=int(d.get("shared", 1)),
        )


def _num(v: float) -> float | int:
    """An integral float as int (Table 3's numbers stay 11787, not 11787.0, in JSON)."""
    return int(v) if float(v).is_integer() and abs(v) < 2**53 else float(v)


# --------------------------------------------------------------------------------------------
# which mountain, which grid


def _get_fire(scenario: Scenario, fire: Fire | str | int) -> Fire:
    if isinstance(fire, Fire):
        return fire
    if isinstance(fire, (int, np.integer)) and not isinstance(fire, bool):
        if not 0 <= int(fire) < len(scenario.fires):
            raise FireError(f"fire: index must be in 0..{len(scenario.fires) - 1}, got {fire}")
        return scenario.fires[int(fire)]
    if isinstance(fire, str):
        try:
            return scenario.fire(fire)
        except KeyError:
            names = ", ".join(f.name for f in scenario.fires)
            raise FireError(f"fire: no fire named {fire!r} (fires: {names})") from None
    raise FireError(f"fire: need a Fire, a fire name or an index, got {fire!r}")


def _hills(scenario: Scenario) -> tuple[Any, ...]:
    t = scenario.terrain
    return t.hills if isinstance(t, GaussianHills) else ()


def fire_hill(scenario: Scenario, fire: Fire | str | int) -> int | None:
    """The index of the mountain a fire belongs to, or ``None`` without hills.

    The scenario's ``hill`` when given (Table 3's pairing), else the hill whose term of
    Eq. 1 is largest at the fire's (x, y); compared as ``log h - u^2 - v^2`` so that a fire
    far from every hill (all terms underflowing to 0) still gets its nearest one. Ties go
    to the lower index.
    """
    f = _get_fire(scenario, fire)
    hills = _hills(scenario)
    if f.hill is not None:
        return int(f.hill)
    if not hills:
        return None
    x, y = f.position[0], f.position[1]
    score = [
        math.log(h.height)
        - ((x - h.center[0]) / h.spread[0]) ** 2
        - ((y - h.center[1]) / h.spread[1]) ** 2
        for h in hills
    ]
    return int(np.argmax(score))


def _axes(scenario: Scenario, step: float) -> tuple[Array, Array]:
    """The workspace grid's x and y nodes, ``lower + step * k`` up to ``upper``."""
    lo, hi = scenario.workspace.lo, scenario.workspace.hi
    out = []
    for a in (0, 1):
        n = int(math.floor((hi[a] - lo[a]) / step + 1e-9)) + 1
        out.append(lo[a] + step * np.arange(n))
    return out[0], out[1]


def _resolve_method(scenario: Scenario, method: str, region: Region | float | None) -> str:
    if method not in ("auto", *METHODS):
        raise FireError(f"method: must be one of auto, {', '.join(METHODS)}; got {method!r}")
    if method == "auto":
        if region is None and scenario.terrain.frame is not None:
            raise FireError(
                "fire: a fire on a georeferenced DEM needs its outline: give it "
                "`perimeter_latlon`, `perimeter` or `area` (and `severity`); an elevation "
                "sum is not an area (docs/real-terrain.md)")
        return "region" if region is not None or not _hills(scenario) else "grid"
    if method in ("grid", "integral") and not _hills(scenario):
        raise FireError(
            f"method: {method!r} needs a Gaussian-hill terrain; this scenario has "
            f"{type(scenario.terrain).__name__} (use method='region')"
        )
    return method


def _as_region(region: Region | float | None) -> Region:
    if region is None:
        return Region()
    if isinstance(region, Region):
        return region
    if isinstance(region, Mapping):
        return Region.from_dict(region)
    if isinstance(region, (int, float)) and not isinstance(region, bool):
        return Region(radius=float(region))
    raise FireError(f"region: need a Region, a radius or None, got {region!r}")


def _check_step(step: float) -> float:
    if isinstance(step, bool) or not isinstance(step, (int, float)) or not (
        math.isfinite(step) and step > 0
    ):
        raise FireError(f"step: must be a finite number > 0, got {step!r}")
    return float(step)


# --------------------------------------------------------------------------------------------
# Eqs. 14-16


def _hill_counts(scenario: Scenario) -> dict[int, int]:
    """How many of the scenario's fires are tied to each hill (:func:`fire_hill`)."""
    counts: dict[int, int] = {}
    for g in scenario.fires:
        k = fire_hill(scenario, g)
        if k is not None:
            counts[k] = counts.get(k, 0) + 1
    return counts


def assess(
    scenario: Scenario,
    fire: Fire | str | int,
    *,
    method: str = "auto",
    region: Region | float | None = None,
    step: float = 1.0,
    rounded: bool = True,
    split: bool = True,
) -> FireAssessment:
    """Eqs. 14-16 for one fire of ``scenario`` (a :class:`Fire`, its name or its index).

    ``method``: ``"grid"`` (Table 3), ``"integral"`` or ``"region"``, see the module text;
    ``"auto"`` takes ``"region"`` when a ``region`` is given or the terrain has no hills,
    else ``"grid"``. ``region``: a :class:`Region`, a radius, or ``None`` (defaults).
    ``step``: grid spacing of the grid method (1: the paper's integer grid). ``rounded``:
    the grid method rounds A_f to an integer as Table 3 does. ``split``: ground shared with
    the scenario's other fires counts once (the module text); ``False``: the whole of it.
    """
    f = _get_fire(scenario, fire)
    return _assess(scenario, f, method, region, step, rounded, split, None)


def _assess(scenario: Scenario, f: Fire, method: str, region: Region | float | None,
            step: float, rounded: bool, split: bool, counts: dict[int, int] | None
            ) -> FireAssessment:
    if method == "auto" and region is None and _has_outline(f):
        return _assess_outline(scenario, f)
    m = _resolve_method(scenario, method, region)
    if m == "region":
        return _assess_region(scenario, f, _as_region(region), split)
    step = _check_step(step)
    k = fire_hill(scenario, f)
    assert k is not None
    shared = 1
    if split:
        if counts is None:
            counts = _hill_counts(scenario)
        shared = max(1, counts.get(k, 0) + (0 if f in scenario.fires else 1))
    hill = _hills(scenario)[k]
    lo, hi = scenario.workspace.lo, scenario.workspace.hi
    if m == "integral":
        # int_a^b exp(-((x - c)/s)^2) dx = s sqrt(pi)/2 (erf((b - c)/s) - erf((a - c)/s))
        ix = hill.spread[0] * math.sqrt(math.pi) / 2 * (
            erf((hi[0] - hill.center[0]) / hill.spread[0])
            - erf((lo[0] - hill.center[0]) / hill.spread[0])
        )
        iy = hill.spread[1] * math.sqrt(math.pi) / 2 * (
            erf((hi[1] - hill.center[1]) / hill.spread[1])
            - erf((lo[1] - hill.center[1]) / hill.spread[1])
        )
        area = float(hill.height * ix * iy) / shared
        px, py = np.clip(hill.center[0], lo[0], hi[0]), np.clip(hill.center[1], lo[1], hi[1])
        sev = float(hill.term(px, py))
        return FireAssessment(f.name, f.position, k, area, sev, area * sev, m, area, 0, 0.0,
                              (float(px), float(py)), None, shared)
    xs, ys = _axes(scenario, step)
    if xs.size * ys.size > MAX_GRID_NODES:  # a big workspace: the hill's window, then coarser
        xs, ys, step = _hill_window(xs, ys, step, hill)
    z = hill.term(xs[None, :], ys[:, None])  # (ny, nx)
    raw = float(z.sum() * step * step) / shared
    area = float(round(raw)) if rounded and math.isfinite(raw) else raw
    j = np.unravel_index(int(np.argmax(z)), z.shape)
    sev = float(z[j])
    return FireAssessment(f.name, f.position, k, area, sev, area * sev, m, raw, int(z.size),
                          step, (float(xs[j[1]]), float(ys[j[0]])), None, shared)


def _hill_window(xs: Array, ys: Array, step: float, hill: Any) -> tuple[Array, Array, float]:
    """The workspace grid ``xs, ys`` cut to the hill's centre +- 8 spreads (outside it the
    term is below ``exp(-64)`` of the peak: nothing a sum can see) and, if that still holds
    more than :data:`MAX_GRID_NODES` nodes, coarsened by a whole factor of ``step``."""
    cx, cy = hill.center
    sx, sy = hill.spread
    xs = xs[np.abs(xs - cx) <= 8 * sx + step]
    ys = ys[np.abs(ys - cy) <= 8 * sy + step]
    n = xs.size * ys.size
    if n > MAX_GRID_NODES:
        k = math.ceil(math.sqrt(n / MAX_GRID_NODES))
        log.info("grid of %d nodes around a hill: step %g -> %g", n, step, step * k)
        xs, ys, step = xs[::k], ys[::k], step * k
    return xs, ys, step


def _region_step(scenario: Scenario, f: Fire, reg: Region) -> float:
    """The grid step for R: ``reg.step``, coarsened by a whole factor when R would hold more
    than :data:`MAX_REGION_NODES` nodes, refined when it would hold no node at all."""
    r = reg.resolved_radius(scenario)
    est = (math.pi if reg.shape == "disc" else 4.0) * r * r / reg.step**2
    if est > MAX_REGION_NODES:
        factor = math.ceil(math.sqrt(est / MAX_REGION_NODES))
        log.info("fire %s: region of radius %g holds ~%.3g nodes at step %g; step %g used",
                 f.name, r, est, reg.step, reg.step * factor)
        return reg.step * factor
    return reg.step


def _has_outline(f: Fire) -> bool:
    return any(getattr(f, k, None) is not None for k in ("perimeter", "perimeter_latlon", "area"))


def _assess_outline(scenario: Scenario, f: Fire) -> FireAssessment:
    """A real fire's A_f and S_f from what was observed (docs/real-terrain.md).

    ``A_f`` is the outline's area in square metres: the geodesic area of
    ``perimeter_latlon`` on the WGS84 ellipsoid (``pyproj.Geod``), or the planar area of
    ``perimeter`` (shapely) times ``scale^2``, or the given ``area``. ``S_f`` is the given
    ``severity`` (1 when not given: the fires are then weighed by their area alone).
    ``F = A_f * S_f`` as Eq. 16; ``method = "outline"``, ``peak`` the outline's centroid.
    """
    from shapely.geometry import Polygon

    if f.perimeter_latlon is not None:
        from pyproj import Geod

        latlon = np.asarray(f.perimeter_latlon, float)
        poly = Polygon(latlon[:, ::-1])  # shapely (x, y) = (lon, lat)
        area, _ = Geod(ellps="WGS84").geometry_area_perimeter(poly)
        area = abs(float(area))
        frame = scenario.frame
        if frame is not None:
            c = frame.from_latlon(poly.centroid.y, poly.centroid.x, frame.origin[2])
            peak = (float(c[0]) / scenario.scale, float(c[1]) / scenario.scale)
        else:
            peak = (float(f.position[0]), float(f.position[1]))
        nodes = len(latlon)
    elif f.perimeter is not None:
        poly = Polygon(f.perimeter)
        area = float(poly.area) * scenario.scale**2
        peak = (float(poly.centroid.x), float(poly.centroid.y))
        nodes = len(f.perimeter)
    else:
        area = float(f.area)  # type: ignore[arg-type]
        peak = (float(f.position[0]), float(f.position[1]))
        nodes = 0
    sev = 1.0 if f.severity is None else float(f.severity)
    return FireAssessment(f.name, f.position, None, area, sev, area * sev, "outline", area,
                          nodes, 0.0, peak)


def _region_nodes(scenario: Scenario, f: Fire, reg: Region) -> tuple[Array, Array]:
    """The grid nodes (x, y), each ``(n,)``, of region R around the fire (``reg.step``)."""
    r = reg.resolved_radius(scenario)
    xs, ys = _axes(scenario, reg.step)
    cx, cy = f.position[0], f.position[1]
    xs = xs[np.abs(xs - cx) <= r + 1e-9]
    ys = ys[np.abs(ys - cy) <= r + 1e-9]
    gx, gy = np.meshgrid(xs, ys)
    gx, gy = gx.ravel(), gy.ravel()
    if reg.shape == "disc":
        inside = (gx - cx) ** 2 + (gy - cy) ** 2 <= r * r * (1 + 1e-12)
        gx, gy = gx[inside], gy[inside]
    return gx, gy


def _resolved(scenario: Scenario, f: Fire, reg: Region) -> Region:
    """``reg`` with its radius resolved and the step :func:`_region_step` picks; a region
    that holds no node of that grid gets a step of radius / 4 (a small workspace)."""
    r = reg.resolved_radius(scenario)
    res = Region(r, reg.shape, _region_step(scenario, f, reg), reg.datum)
    if _region_nodes(scenario, f, res)[0].size == 0:
        fine = Region(r, reg.shape, r / 4.0, reg.datum)
        if _region_nodes(scenario, f, fine)[0].size:
            log.info("fire %s: region of radius %g holds no node at step %g; step %g used",
                     f.name, r, res.step, fine.step)
            return fine
        raise FireError(
            f"region.radius: {r} around {f.name} at ({f.position[0]}, {f.position[1]}) holds "
            f"no node of the step-{res.step} grid; use a larger radius or a smaller step")
    return res


def _share_weights(scenario: Scenario, reg: Region, x: Array, y: Array) -> Array:
    """``1 / k`` at each point (x, y), k the number of the scenario's fires whose region R
    (radius and shape of ``reg``) holds it (at least 1)."""
    from scipy.spatial import cKDTree

    centres = np.array([g.position[:2] for g in scenario.fires], float)
    tree = cKDTree(centres)
    pts = np.column_stack([x, y])
    r = float(reg.resolved_radius(scenario))
    k = tree.query_ball_point(pts, r * (1 + 1e-12) + 1e-9,
                              p=2.0 if reg.shape == "disc" else np.inf, return_length=True)
    return 1.0 / np.maximum(np.asarray(k, float), 1.0)


def _region_field(scenario: Scenario, f: Fire, reg: Region) -> tuple[Array, Array, Array]:
    """Nodes of R and Z above the datum there: x, y, z, each ``(n,)``."""
    gx, gy = _region_nodes(scenario, f, reg)
    z = terrain_ground(scenario.terrain, gx, gy)  # a DEM's posts, read bilinearly
    datum = 0.0 if reg.datum == "zero" else float(z.min()) if reg.datum == "min" else float(
        reg.datum)
    return gx, gy, z - datum


def _assess_region(scenario: Scenario, f: Fire, reg: Region, split: bool = True
                   ) -> FireAssessment:
    """Eqs. 14-16 literally, over region R around the fire."""
    resolved = _resolved(scenario, f, reg)
    gx, gy, z = _region_field(scenario, f, resolved)
    w = _share_weights(scenario, resolved, gx, gy) if split else 1.0
    area = float((z * w).sum() * resolved.step * resolved.step)
    i = int(np.argmax(z))
    sev = float(z[i])
    return FireAssessment(f.name, f.position, None, area, sev, area * sev, "region", area,
                          int(z.size), resolved.step, (float(gx[i]), float(gy[i])), resolved)


def assess_all(scenario: Scenario, **kwargs: Any) -> tuple[FireAssessment, ...]:
    """:func:`assess` for every fire of the scenario, in mission order (same keywords)."""
    opts = {"method": "auto", "region": None, "step": 1.0, "rounded": True, "split": True}
    bad = set(kwargs) - set(opts)
    if bad:
        raise FireError(f"{sorted(bad)[0]}: unknown keyword of assess (use "
                        f"{', '.join(opts)})")
    opts.update(kwargs)
    counts = _hill_counts(scenario) if opts["split"] and _hills(scenario) else None
    return tuple(_assess(scenario, f, opts["method"], opts["region"], opts["step"],
                         opts["rounded"], opts["split"], counts) for f in scenario.fires)


# --------------------------------------------------------------------------------------------
# the paper's ABC mechanism: onlooker UAVs measure the fire


@dataclass(frozen=True)
class FireIdentification:
    """What ``samples`` UAV readings of a fire's height field tell (Sections 3.3 and 4.3).

    ``severity`` the largest reading (the ABC's best), ``area`` the estimate of A_f from
    all readings, ``control`` their product; ``exact`` the :func:`assess` values they
    estimate; ``severity_error``/``area_error``/``control_error`` relative errors against
    ``exact``. ``points`` the readings' (x, y), ``(samples, 2)``, and ``values``
    ``(samples,)``; ``abc`` the colony's :class:`~swarm.optimisers.abc.ABCResult`.
    """

    name: str
    samples: int
    severity: float
    area: float
    control: float
    exact: FireAssessment
    severity_error: float
    area_error: float
    control_error: float
    time_s: float
    points: Array = field(repr=False)
    values: Array = field(repr=False)
    abc: Any = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "samples": self.samples,
            "severity": self.severity,
            "area": self.area,
            "control": self.control,
            "exact": self.exact.to_dict(),
            "severity_error": self.severity_error,
            "area_error": self.area_error,
            "control_error": self.control_error,
            "time_s": self.time_s,
        }


def identify(
    scenario: Scenario,
    fire: Fire | str | int,
    samples: int = 500,
    *,
    seed: int | np.random.Generator | None = None,
    params: ABCParams | None = None,
    method: str = "auto",
    region: Region | float | None = None,
    step: float = 1.0,
    survey: float = 0.5,
) -> FireIdentification:
    """Onlooker UAVs measure a fire with the bee colony (Eqs. 11-13), ``samples`` readings.

    The field the UAVs read is the one :func:`assess` sums: the fire's mountain term over
    the workspace (grid/integral methods), or the height above the datum inside region R
    (region method; 0 outside R, the datum taken from the exact assessment), over the
    bounding box of the assessed domain.

    A fraction ``survey`` of the readings is a space-filling sweep of that box (a scrambled
    Halton sequence: "the member UAVs detect the overall fire situation"); the rest are the
    colony's (the ABC maximises the field, so S_f is the largest reading). A colony alone
    piles its readings onto the peak and leaves the flanks unseen, which caps the area
    estimate's accuracy (about 3 % for yan2024 however many samples); the sweep lifts the
    cap. A_f is then estimated model-free from all readings: they are interpolated
    (piecewise-linear on their Delaunay triangulation, nearest reading outside their hull)
    onto the assessment's grid and summed, ``step^2`` per node, as Eq. 14 sums the true
    field. Errors are relative to :func:`assess` (unrounded). Exactly ``samples`` readings
    are used.
    """
    from scipy.interpolate import griddata

    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 4:
        raise FireError(f"samples: need an integer >= 4, got {samples!r}")
    if not (isinstance(survey, (int, float)) and 0.0 <= survey < 1.0):
        raise FireError(f"survey: must be a fraction in [0, 1), got {survey!r}")
    n_sweep = int(round(survey * samples))
    n_abc = int(samples) - n_sweep
    if n_abc < 4:
        raise FireError(f"survey: leaves {n_abc} of {samples} readings to the colony, need 4")
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    f = _get_fire(scenario, fire)
    exact = assess(scenario, f, method=method, region=region, step=step, rounded=False)
    if exact.method == "outline":
        raise FireError(f"fire: {f.name} is assessed from its observed outline; there is no "
                        "height field for the UAVs to sample")
    lo, hi = scenario.workspace.lo[:2], scenario.workspace.hi[:2]
    if exact.method == "region":
        assert exact.region is not None
        reg = exact.region
        gx, gy, zr = _region_field(scenario, f, reg)
        datum = float((terrain_ground(scenario.terrain, gx, gy) - zr)[0])
        r = reg.resolved_radius(scenario)
        c = np.asarray(f.position[:2])
        lo, hi = np.maximum(lo, c - r), np.minimum(hi, c + r)

        def field_(p: Array) -> Array:
            z = terrain_ground(scenario.terrain, p[:, 0], p[:, 1]) - datum
            d = p - c
            inside = (
                np.einsum("ij,ij->i", d, d) <= r * r
                if reg.shape == "disc"
                else np.all(np.abs(d) <= r, axis=1)
            )
            return np.where(inside, z, 0.0)

        grid = np.column_stack([gx, gy])
        cell = reg.step**2
        share = _share_weights(scenario, reg, gx, gy)  # ground shared with fires counts once
    else:
        hill = _hills(scenario)[exact.hill]  # type: ignore[index]

        def field_(p: Array) -> Array:
            return hill.term(p[:, 0], p[:, 1])

        xs, ys = _axes(scenario, _check_step(step))
        gx, gy = np.meshgrid(xs, ys)
        grid = np.column_stack([gx.ravel(), gy.ravel()])
        cell = _check_step(step) ** 2
        share = 1.0 / exact.shared  # the hill's A_f split among its fires

    seen: list[Array] = []
    vals: list[Array] = []

    def readings(p: Array) -> Array:
        z = field_(p)
        seen.append(p.copy())
        vals.append(z)
        return -z  # the colony minimises

    if n_sweep:
        from scipy.stats import qmc

        sweep = qmc.Halton(2, scramble=True, seed=rng).random(n_sweep)
        readings(lo + sweep * (hi - lo))
    prm = params or ABCParams(sources=max(2, min(25, n_abc // 10)), iterations=10**6)
    res = abc_minimize(readings, lo, hi, prm, seed=rng, max_nfev=n_abc)
    pts = np.concatenate(seen)[:samples]
    z = np.concatenate(vals)[:samples]
    sev = float(z.max())
    est = griddata(pts, z, grid, method="linear")
    hole = np.isnan(est)
    if hole.any():
        est[hole] = griddata(pts, z, grid[hole], method="nearest")
    area = float((est * share).sum() * cell)
    ctrl = area * sev

    def rel(a: float, b: float) -> float:
        return abs(a - b) / abs(b) if b != 0 else abs(a - b)

    out = FireIdentification(
        f.name, int(samples), sev, area, ctrl, exact, rel(sev, exact.severity),
        rel(area, exact.area), rel(ctrl, exact.control), time.perf_counter() - t0, pts, z, res,
    )
    log.debug("identify %s: %d samples, S_f %.4g (exact %.4g), A_f %.6g (exact %.6g)",
              f.name, samples, sev, exact.severity, area, exact.area)
    return out
