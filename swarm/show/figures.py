"""The paper's figures, drawn with matplotlib: terrain (Figs. 3, 7), paths (Figs. 8-9),
convergence (Fig. 10) and fire assessment / allocation (Fig. 11), fit for a paper.

Every function returns a ``matplotlib.figure.Figure`` (nothing is shown or saved unless
asked), so notebooks display them and the command saves them with :func:`save_all` as PNG,
PDF or SVG. The colour map runs from blue (low) to yellow (high), as the paper's.

What makes them fit for print (docs/view.md):

* every axis carries its unit (:func:`length_unit`: the scenario's ``units``, or metres via
  its ``scale`` when that is not 1, and km when the extent is large);
* ``constrained_layout`` everywhere, so no label is clipped (the tests check every text's
  bounding box against the figure's);
* a leg colour cycle that stays distinct for 20 legs (:func:`leg_colours`: matplotlib's
  tab10, then tab20's light tones, then evenly spaced hues), and arrows giving each flown
  path's direction;
* on a DEM (a :class:`trajopt.Heightmap`), the terrain is shown as a hillshade
  (matplotlib's ``LightSource``, Horn's slope/aspect shading) instead of the paper's
  mountain, and the 3-D views use a stated vertical exaggeration
  (:func:`vertical_exaggeration`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import TYPE_CHECKING, Any

import numpy as np

from trajopt import GaussianHills, Hill, Workspace
from trajopt.base.errors import InputError
from trajopt.terrains.terrain import is_dem

from ..runtime.fileio import save_figure
from .timeline import TIMELINE_FIGURES

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from ..scenarios.scenario import Scenario
    from ..strategy.missionfile import MissionResult

__all__ = [
    "FORMATS",
    "LengthUnit",
    "leg_colours",
    "length_unit",
    "vertical_exaggeration",
    "terrain_figure",
    "one_mountain_figure",
    "hillshade_figure",
    "paths_3d_figure",
    "paths_top_figure",
    "convergence_figure",
    "allocation_figure",
    "save_all",
]

CMAP = "viridis"  # blue -> yellow, like the paper's MATLAB parula
DEM_CMAP = "gist_earth"  # the usual hypsometric tints for real terrain
#: File formats :func:`save_all` writes (``fireswarm mission --format``).
FORMATS = ("png", "pdf", "svg")
#: Every figure file name a mission run writes (without the format's suffix): the paper's
#: figures (:func:`save_all`) and the dispatch's timeline (:mod:`swarm.show.timeline`).
FIGURE_NAMES = ("fig03_dem_hillshade", "fig03_one_mountain", "fig07_terrain_fires",
                "fig08_paths_3d", "fig09_paths_top", "fig10_convergence", "fig11_allocation",
                *TIMELINE_FIGURES)
#: The figure resolutions accepted (dots per inch; screens 100-150, print 300-600).
MIN_DPI, MAX_DPI = 10.0, 1200.0
#: Largest side of a raster figure (pixels): Agg's limit is just under 2^16.
MAX_SIDE_PX = 2 ** 16 - 1


class FigureOptionError(InputError):
    """A figure option (``--dpi``, ``--format``) that cannot be honoured; the message names it."""


def check_figure_options(dpi: Any, fmt: str = "png", rows: int = 0) -> float:
    """``dpi`` and ``fmt`` checked before anything is planned: a format of :data:`FORMATS`, a
    finite resolution in [:data:`MIN_DPI`, :data:`MAX_DPI`] at which the tallest raster
    figure (the
    dispatch's Gantt chart has ``rows`` rows) stays within :data:`MAX_SIDE_PX`; returns the
    resolution. :class:`FigureOptionError` naming the option otherwise."""
    import math

    from .timeline import gantt_size

    if fmt not in FORMATS:
        raise FigureOptionError(f"--format: unknown figure format {fmt!r} (use "
                                f"{', '.join(FORMATS)})")
    if isinstance(dpi, bool) or not isinstance(dpi, (int, float)) or not (
            math.isfinite(dpi) and MIN_DPI <= dpi <= MAX_DPI):
        raise FigureOptionError(f"--dpi: need a number in [{MIN_DPI:g}, {MAX_DPI:g}], got "
                                f"{dpi!r}")
    if fmt == "png":
        side = max(15.0, *gantt_size(rows)) * dpi
        if side > MAX_SIDE_PX:
            most = math.floor(MAX_SIDE_PX / max(15.0, *gantt_size(rows)))
            raise FigureOptionError(f"--dpi: {dpi:g} makes a figure {side:,.0f} px on a side "
                                    f"(the Gantt chart of {rows} UAVs), more than "
                                    f"{MAX_SIDE_PX:,}; use --dpi {most} or less, or --format "
                                    "pdf")
    return float(dpi)
#: Extent (in metres) from which horizontal axes are labelled in km.
KM_FROM = 5000.0
_METRES = ("m", "metre", "metres", "meter", "meters")
_FIRE_KW = dict(marker="*", c="red", edgecolors="k", linewidths=0.6)


def _plt():
    import matplotlib.pyplot as plt  # headless machines fall back to Agg by themselves

    return plt


# --------------------------------------------------------------------------------------------
# units, colours, exaggeration (shared with swarm.show.view)


@dataclass(frozen=True)
class LengthUnit:
    """How a length in scenario units is shown: ``value * factor`` in ``label``."""

    label: str
    factor: float = 1.0

    def __call__(self, v: Any) -> np.ndarray:
        return np.asarray(v, float) * self.factor


def length_unit(units: str = "m", scale: float = 1.0, extent: float = 0.0,
                km: bool = True) -> LengthUnit:
    """The unit an axis of ``extent`` scenario units is labelled in.

    With ``scale != 1`` (metres per unit) or metre ``units``, lengths are shown in metres
    (``value * scale``), in km when ``km`` and the extent reaches :data:`KM_FROM`; otherwise
    in the scenario's own ``units`` (e.g. an abstract grid unit at scale 1).
    """
    scale = float(scale)
    if scale != 1.0 or str(units).lower() in _METRES:
        if km and extent * scale >= KM_FROM:
            return LengthUnit("km", scale / 1000.0)
        return LengthUnit("m", scale)
    return LengthUnit(str(units), 1.0)


def _units(sc: Scenario) -> tuple[LengthUnit, LengthUnit]:
    """(horizontal, vertical) units of a scenario's axes; heights never in km."""
    ws = sc.workspace
    ext = float(max(ws.upper[0] - ws.lower[0], ws.upper[1] - ws.lower[1]))
    return (length_unit(sc.units, sc.scale, ext),
            length_unit(sc.units, sc.scale, km=False))


def leg_colours(n: int) -> list[str]:
    """``n`` colours (hex) that stay distinct: tab10, then tab20's light tones (20 in all),
    then evenly spaced hues of a perceptually ordered map (turbo) for more."""
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    t10 = [to_hex(c) for c in colormaps["tab10"].colors]
    t20 = [to_hex(c) for c in colormaps["tab20"].colors]
    base = t10 + t20[1::2]
    if n <= len(base):
        return base[:n]
    extra = [to_hex(colormaps["turbo"](x)) for x in np.linspace(0.05, 0.95, n - len(base))]
    return base + extra


def _nice(x: float) -> float:
    for v in (1, 1.5, 2, 3, 4, 5, 6, 8, 10, 15, 20, 30, 50):
        if x <= v * 1.25:
            return float(v)
    return 50.0


def vertical_exaggeration(terrain: Any, workspace: Workspace, scale: float = 1.0,
                          relief_share: float = 0.25) -> float:
    """The vertical exaggeration for a 3-D view: 1 on the paper's analytic terrain (true
    proportions); on a heightmap the round number (1, 1.5, 2, 3, ... 50) that makes the
    relief about ``relief_share`` of the larger horizontal extent."""
    if not is_dem(terrain):
        return 1.0
    relief = float(np.ptp(terrain.heights)) * scale
    ext = float(max(workspace.upper[0] - workspace.lower[0],
                    workspace.upper[1] - workspace.lower[1])) * scale
    if relief <= 0:
        return 1.0
    return max(1.0, _nice(relief_share * ext / relief))


def _ve_text(ve: float) -> str:
    return f"vertical exaggeration x{ve:g}"


# --------------------------------------------------------------------------------------------
# terrain drawing


def _grid(terrain: Any, ws: Workspace, n: int = 161) -> tuple[np.ndarray, ...]:
    """Terrain on a grid over the workspace: the heightmap's own cells (every k-th, at most
    ``2 n`` a side) or ``n`` x ``n`` samples of the analytic surface."""
    if is_dem(terrain):
        kx = max(1, int(np.ceil(len(terrain.x) / (2 * n))))
        ky = max(1, int(np.ceil(len(terrain.y) / (2 * n))))
        x, y = terrain.x[::kx], terrain.y[::ky]
        xx, yy = np.meshgrid(x, y)
        return xx, yy, terrain.heights[::ky, ::kx]
    x = np.linspace(ws.lower[0], ws.upper[0], n)
    y = np.linspace(ws.lower[1], ws.upper[1], n)
    xx, yy = np.meshgrid(x, y)
    return xx, yy, terrain.height(xx, yy)


def hillshade(z: np.ndarray, dx: float, dy: float, vert_exag: float = 1.0,
              cmap: str = DEM_CMAP) -> np.ndarray:
    """RGBA hillshade of heights ``z[j, i]`` (row j along +y, i.e. south first) with cell
    sizes ``dx``, ``dy`` in the heights' unit: matplotlib's ``LightSource`` (sun from the
    north-west at 45 degrees) blending the hypsometric colours ``cmap`` ('overlay' mode).
    Returned north row first, as an image is drawn."""
    from matplotlib import colormaps
    from matplotlib.colors import LightSource

    ls = LightSource(azdeg=315, altdeg=45)
    zn = np.asarray(z, float)[::-1]  # LightSource expects image order (north first)
    return ls.shade(zn, cmap=colormaps[cmap], blend_mode="overlay", vert_exag=vert_exag,
                    dx=dx, dy=dy)


def _dem(sc: Scenario) -> bool:
    return is_dem(sc.terrain)


def _z_limits(sc: Scenario, extra: Sequence[np.ndarray] = ()) -> tuple[float, float]:
    """Vertical range: the workspace on analytic terrain (the paper's box); on a DEM the
    ground and the paths with a 5 % margin (the workspace ceiling is often far above)."""
    ws = sc.workspace
    if not _dem(sc):
        return float(ws.lower[2]), float(ws.upper[2])
    z = sc.terrain.heights
    lo, hi = float(z.min()), float(z.max())
    for p in extra:
        if len(p):
            hi = max(hi, float(np.max(p[:, 2])))
    pad = 0.05 * (hi - lo or 1.0)
    return lo - pad, hi + pad


def _surface(ax: Any, sc: Scenario, alpha: float = 1.0, n: int = 121,
             paths: Sequence[np.ndarray] = ()) -> float:
    """Draw the terrain surface on a 3-D axes in display units; returns the exaggeration."""
    terrain, ws = sc.terrain, sc.workspace
    hu, vu = _units(sc)
    xx, yy, zz = _grid(terrain, ws, n)
    dem = _dem(sc)
    if dem:  # a few hundred cells a side are plenty for a surface
        k = max(1, int(np.ceil(max(zz.shape) / n)))
        xx, yy, zz = xx[::k, ::k], yy[::k, ::k], zz[::k, ::k]
    ax.plot_surface(hu(xx), hu(yy), vu(zz), cmap=DEM_CMAP if dem else CMAP, linewidth=0,
                    antialiased=True, alpha=alpha, rcount=zz.shape[0], ccount=zz.shape[1])
    z0, z1 = _z_limits(sc, paths)
    ax.set_xlim(hu(ws.lower[0]), hu(ws.upper[0]))
    ax.set_ylim(hu(ws.lower[1]), hu(ws.upper[1]))
    ax.set_zlim(vu(z0), vu(z1))
    ve = vertical_exaggeration(terrain, ws, sc.scale)
    # true proportions (in metres), the heights stretched by the stated exaggeration
    ex = (ws.upper[0] - ws.lower[0]) * sc.scale
    ey = (ws.upper[1] - ws.lower[1]) * sc.scale
    ez = (z1 - z0) * sc.scale * ve
    m = max(ex, ey, ez)
    ax.set_box_aspect((ex / m, ey / m, ez / m), zoom=0.88)
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):  # a flat DEM box has little room for ticks
        axis.set_major_locator(MaxNLocator(5 if dem else 6))
    ax.set_xlabel(f"x east ({hu.label})")
    ax.set_ylabel(f"y north ({hu.label})")
    ax.set_zlabel(f"z ({vu.label})")
    return ve


def _top(ax: Any, sc: Scenario, fig: Any, colorbar: bool = True) -> None:
    """Top view: filled contours of Eq. 1, or a hillshade of a DEM, in display units."""
    terrain, ws = sc.terrain, sc.workspace
    hu, vu = _units(sc)
    xx, yy, zz = _grid(terrain, ws)
    if _dem(sc):
        from matplotlib import colormaps
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize

        x, y = xx[0], yy[:, 0]
        dx, dy = float(np.diff(x).mean()), float(np.diff(y).mean())
        ve = vertical_exaggeration(terrain, ws, sc.scale)
        rgb = hillshade(zz * sc.scale, dx * sc.scale, dy * sc.scale, ve)
        ext = [hu(x[0] - dx / 2), hu(x[-1] + dx / 2), hu(y[0] - dy / 2), hu(y[-1] + dy / 2)]
        ax.imshow(rgb, extent=ext, origin="upper", interpolation="bilinear")
        ax.contour(hu(xx), hu(yy), vu(zz), levels=10, colors="k", linewidths=0.3, alpha=0.35)
        sm = ScalarMappable(Normalize(vu(zz.min()), vu(zz.max())), colormaps[DEM_CMAP])
        if colorbar:
            fig.colorbar(sm, ax=ax, shrink=0.85, label=f"ground height ({vu.label})")
    else:
        cs = ax.contourf(hu(xx), hu(yy), vu(zz), levels=24, cmap=CMAP)
        ax.contour(hu(xx), hu(yy), vu(zz), levels=12, colors="k", linewidths=0.3, alpha=0.4)
        if colorbar:
            fig.colorbar(cs, ax=ax, shrink=0.85, label=f"Z ({vu.label})")
    ax.set_xlim(hu(ws.lower[0]), hu(ws.upper[0]))
    ax.set_ylim(hu(ws.lower[1]), hu(ws.upper[1]))
    ax.set_aspect("equal")
    ax.set_xlabel(f"x east ({hu.label})")
    ax.set_ylabel(f"y north ({hu.label})")


def _mark_fires(ax: Any, sc: Scenario, three_d: bool, labels: bool = True) -> None:
    hu, vu = _units(sc)
    pts = np.array([f.position for f in sc.fires], float)
    st = np.asarray(sc.start, float)
    x, y, z = hu(pts[:, 0]), hu(pts[:, 1]), vu(pts[:, 2])
    if three_d:
        ax.scatter(x, y, z, s=160, depthshade=False, label="fire points", zorder=10, **_FIRE_KW)
        ax.scatter([hu(st[0])], [hu(st[1])], [vu(st[2])], marker="s", s=70, c="white",
                   edgecolors="k", depthshade=False, label="start", zorder=10)
        if labels:
            dz = 0.04 * float(np.subtract(*ax.get_zlim()[::-1]))
            for f, xi, yi, zi in zip(sc.fires, x, y, z):
                ax.text(xi, yi, zi + dz, f.name, fontsize=9)
    else:
        ax.scatter(x, y, s=170, label="fire points", zorder=10, **_FIRE_KW)
        ax.scatter([hu(st[0])], [hu(st[1])], marker="s", s=70, c="white", edgecolors="k",
                   label="start", zorder=10, clip_on=False)
        if labels:
            for f, xi, yi in zip(sc.fires, x, y):
                ax.annotate(f.name, (xi, yi), xytext=(5, 5), textcoords="offset points",
                            fontsize=9, color="white", weight="bold")


def _arrows_2d(ax: Any, pts: np.ndarray, colour: str, at: Sequence[float] = (0.35, 0.7)
               ) -> None:
    """Arrow heads along a path ``(K, 2)`` (display units) at arc-length fractions ``at``."""
    if len(pts) < 3:
        return
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    if s[-1] <= 0:
        return
    for f in at:
        k = int(np.searchsorted(s, f * s[-1]))
        k = min(max(k, 1), len(pts) - 1)
        j = min(len(pts) - 1, int(np.searchsorted(s, s[k] + 0.01 * s[-1])))
        if j <= k - 1 or np.allclose(pts[j], pts[k - 1]):
            continue
        ax.annotate("", xy=pts[j], xytext=pts[k - 1], zorder=7,
                    arrowprops=dict(arrowstyle="-|>", color=colour, lw=1.6, mutation_scale=16,
                                    shrinkA=0, shrinkB=0))


def _arrows_3d(ax: Any, pts: np.ndarray, colour: str, length: float,
               at: Sequence[float] = (0.35, 0.7)) -> None:
    """Direction arrows (``quiver``) along a 3-D path ``(K, 3)`` in display units."""
    if len(pts) < 3:
        return
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    if s[-1] <= 0:
        return
    k = np.clip(np.searchsorted(s, np.asarray(at) * s[-1]), 1, len(pts) - 2)
    d = pts[k + 1] - pts[k - 1]
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    ax.quiver(*pts[k].T, *d.T, length=length, normalize=True, color=colour,
              arrow_length_ratio=0.6, linewidth=2.0)


# --------------------------------------------------------------------------------------------
# the figures


def terrain_figure(terrain: Any, workspace: Workspace, scenario: Scenario | None = None,
                   title: str = "") -> Figure:
    """Front (3-D) and top view of a terrain, with fire points if a scenario is given
    (Fig. 3 for one mountain, Fig. 7 for the five); a DEM's top view is hillshaded."""
    sc = scenario if scenario is not None else _bare(terrain, workspace)
    plt = _plt()
    fig = plt.figure(figsize=(13, 6), layout="constrained")
    # one sub-figure each: the 3-D box's layout then does not set the map's margins
    left, right = fig.subfigures(1, 2, width_ratios=(1.1, 1), wspace=0.02)
    ax = left.add_subplot(projection="3d")
    ve = _surface(ax, sc)
    ax.view_init(elev=22 if _dem(sc) else 18, azim=-60)
    ax.set_title("(a) front view" + (f" ({_ve_text(ve)})" if _dem(sc) else ""))
    ax2 = right.add_subplot()
    _top(ax2, sc, right)
    ax2.set_title("(b) top view" + (" (hillshade)" if _dem(sc) else ""))
    if scenario is not None:
        _mark_fires(ax, sc, True)
        _mark_fires(ax2, sc, False)
        if isinstance(terrain, GaussianHills):
            hu, _ = _units(sc)
            for i, h in enumerate(terrain.hills):
                ax2.annotate(f"M{i + 1}", tuple(hu(h.center)), ha="center", va="center",
                             fontsize=8, color="k", alpha=0.8)
    if title:
        fig.suptitle(title)
    return fig


def _bare(terrain: Any, workspace: Workspace) -> Any:
    """A stand-in scenario (no fires) to draw a bare terrain with the scenario helpers."""
    from types import SimpleNamespace

    return SimpleNamespace(terrain=terrain, workspace=workspace, units="m", scale=1.0,
                           fires=(), start=(0.0, 0.0, 0.0))


def one_mountain_figure() -> Figure:
    """Fig. 3: the single mountain of Section 3.1 (z0 = 0, centre (40, 40), h = 40,
    spread (8, 8)) over 0..100."""
    t = GaussianHills((Hill((40, 40), 40, (8, 8)),))
    return terrain_figure(t, Workspace((0, 0, 0), (100, 100, 100)),
                          title="Fig. 3: one modelled mountain (Eq. 1)")


def hillshade_figure(scenario: Scenario) -> Figure:
    """Fig. 3 for a DEM scenario: the real terrain as a hillshade (matplotlib
    ``LightSource``) with the start and the fires, instead of the paper's mountain."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 7), layout="constrained")
    _top(ax, scenario, fig)
    _mark_fires(ax, scenario, False)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.85)
    ve = vertical_exaggeration(scenario.terrain, scenario.workspace, scenario.scale)
    ax.set_title(f"Fig. 3 (DEM): the terrain of {scenario.name}, hillshaded\n"
                 f"(sun from the NW at 45 deg, shading {_ve_text(ve)})", fontsize=11)
    return fig


def _leg_paths(mission: MissionResult) -> list[tuple[Any, np.ndarray, np.ndarray | None]]:
    out = []
    for leg in mission.legs:
        seed = leg.pso.path.sample(400)
        ref = leg.refined.path.sample(400) if leg.refined is not None else None
        out.append((leg, seed, ref))
    return out


def _flown(leg: Any, seed: np.ndarray, ref: np.ndarray | None) -> np.ndarray:
    from ..planning.legs import flown

    return ref if ref is not None and flown(leg) == "refined" else seed


def paths_3d_figure(mission: MissionResult, elev: float = 28, azim: float = -62) -> Figure:
    """Fig. 8: the flight path in 3-D over the terrain (PSO seed dashed, refined solid,
    arrows along the flown path); a DEM with its stated vertical exaggeration."""
    plt = _plt()
    sc = mission.scenario
    hu, vu = _units(sc)
    paths = _leg_paths(mission)
    colours = leg_colours(len(paths))
    fig = plt.figure(figsize=(10, 7.5), layout="constrained")
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    ve = _surface(ax, sc, alpha=0.55, n=90, paths=[s for _, s, _ in paths])
    span = float(np.subtract(*ax.get_xlim()[::-1]))
    for i, (leg, seed, ref) in enumerate(paths):
        c = colours[i]
        disp = lambda p: np.column_stack([hu(p[:, 0]), hu(p[:, 1]), vu(p[:, 2])])  # noqa: E731
        style = "--" if ref is not None else "-"
        ax.plot(*disp(seed).T, style, color=c, lw=1.4 if ref is not None else 2.2,
                label=f"P{i + 1} PSO" if ref is not None else f"P{i + 1}", zorder=5)
        if ref is not None:
            ax.plot(*disp(ref).T, "-", color=c, lw=2.4, label=f"P{i + 1} {mission.refine}",
                    zorder=6)
        ax.scatter(*disp(leg.pso.path.waypoints).T, s=12, color=c, depthshade=False)
        _arrows_3d(ax, disp(_flown(leg, seed, ref)), c, 0.05 * span)
    _mark_fires(ax, sc, True)
    ax.view_init(elev=elev, azim=azim)
    ax.set_title("Fig. 8: UAV flight path locating the fire points"
                 + (f" ({_ve_text(ve)})" if _dem(sc) else ""))
    fig.legend(loc="outside right upper", fontsize=7, ncol=1 if len(paths) <= 12 else 2)
    return fig


def paths_top_figure(mission: MissionResult) -> Figure:
    """Fig. 9: top view of the flight path (PSO seed dashed, refined solid, arrows along
    the flown path); a DEM hillshaded."""
    plt = _plt()
    sc = mission.scenario
    hu, _ = _units(sc)
    paths = _leg_paths(mission)
    colours = leg_colours(len(paths))
    fig, ax = plt.subplots(figsize=(9.5, 7), layout="constrained")
    _top(ax, sc, fig)
    for i, (leg, seed, ref) in enumerate(paths):
        c = colours[i]
        ax.plot(hu(seed[:, 0]), hu(seed[:, 1]), "--" if ref is not None else "-", color=c,
                lw=1.3 if ref is not None else 2.2,
                label=f"P{i + 1} PSO" if ref is not None else f"P{i + 1}")
        if ref is not None:
            ax.plot(hu(ref[:, 0]), hu(ref[:, 1]), "-", color=c, lw=2.3,
                    label=f"P{i + 1} {mission.refine}")
        wp = leg.pso.path.waypoints
        ax.plot(hu(wp[:, 0]), hu(wp[:, 1]), "o", ms=3, color=c)
        fl = _flown(leg, seed, ref)
        _arrows_2d(ax, np.column_stack([hu(fl[:, 0]), hu(fl[:, 1])]), c)
    _mark_fires(ax, sc, False)
    ax.set_title("Fig. 9: top view of the UAV flight path")
    fig.legend(loc="outside right upper", fontsize=7, ncol=1 if len(paths) <= 12 else 2)
    return fig


def convergence_figure(mission: MissionResult) -> Figure:
    """Fig. 10: best fitness against iteration for each leg's PSO (settling marked)."""
    plt = _plt()
    sc = mission.scenario
    hu, _ = _units(sc)
    colours = leg_colours(len(mission.legs))
    fig, ax = plt.subplots(figsize=(8.5, 5), layout="constrained")
    for i, leg in enumerate(mission.legs):
        h = hu(leg.pso.result.history)
        c = colours[i]
        ax.plot(np.arange(1, len(h) + 1), h, color=c, lw=1.8,
                label=f"Path{i + 1} ({leg.source}->{leg.target})")
        k = leg.pso.result.converged_at
        if 1 <= k <= len(h):
            ax.plot([k], [h[k - 1]], "o", color=c, ms=5)
    ax.set_xlabel("iteration")
    ax.set_ylabel(f"best fitness: length + penalty ({hu.label})")
    ax.set_yscale("log")
    ax.set_title(f"Fig. 10: optimal fitness against iteration (PSO preset '{mission.preset}'; "
                 "dots: settled)", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, ncol=1 if len(mission.legs) <= 10 else 2)
    return fig


#: Assessment methods whose A_f sums heights over cells (Eq. 14 read literally: a volume).
HEIGHT_SUM_METHODS = ("grid", "integral", "region")


def allocation_figure(rows: Sequence[dict[str, Any]], n_uavs: int, unit: str = "m") -> Figure:
    """Fig. 11: each fire's A_f, S_f, F_contrl (Eqs. 14-16) and its UAV count (Eq. 12).

    ``rows`` are the ``fires`` entries of ``mission.json`` (name, area, severity, control,
    probability, uavs.proportional, uavs.milp, method); ``unit`` the scenario's length unit
    the values are in. A fire assessed by summing heights over cells (``method`` grid,
    integral or region: the paper's Eq. 14) has A_f in unit^3 (height times cell area) and
    S_f a height; one assessed from its outline has A_f in m^2 and a given severity. A fire
    not assessed (no value) shows "n/a".
    """
    plt = _plt()
    names = [r["name"] for r in rows]
    x = np.arange(len(rows))
    summed = [r.get("method", "grid") in HEIGHT_SUM_METHODS for r in rows]
    if all(summed):
        a_lab, s_lab = f"A_f: height sum ({unit}$^3$)", f"S_f: peak height ({unit})"
    elif not any(summed):
        a_lab, s_lab = "A_f: outline area (m$^2$)", "S_f: given severity"
    else:
        a_lab, s_lab = f"A_f ({unit}$^3$ height sum or m$^2$ outline)", f"S_f ({unit} or given)"
    fig, axes = plt.subplots(1, 4, figsize=(15, 4.4), layout="constrained")
    ylabels = (a_lab, s_lab, "F_contrl = A_f x S_f")
    for ax, key, label, ylab in zip(axes[:3], ("area", "severity", "control"),
                                    ("fire area A_f (Eq. 14)", "severity S_f (Eq. 15)",
                                     "F_contrl = A_f x S_f (Eq. 16)"), ylabels):
        vals = [np.nan if r.get(key) is None else float(r[key]) for r in rows]
        bars = ax.bar(x, vals, color="#e4572e")
        ax.bar_label(bars, labels=["" if np.isnan(v) else f"{v:,.0f}" for v in vals],
                     fontsize=7)
        for xi in x[np.isnan(vals)]:  # a bar of no height: say why
            ax.annotate("not\nassessed", (xi, 0), xytext=(0, 3), textcoords="offset points",
                        ha="center", va="bottom", fontsize=7, color="#555")
        ax.set_xticks(x, names)
        ax.set_xlim(-0.6, len(rows) - 0.4)  # a fire with no bar keeps its place
        ax.set_xlabel("fire")
        ax.set_ylabel(ylab)
        ax.set_title(label, fontsize=10)
        ax.margins(y=0.12)
    ax = axes[3]

    def counts(key: str) -> list[float]:  # a failed allocation has None counts
        return [np.nan if r.get("uavs", {}).get(key) is None else r["uavs"][key] for r in rows]

    prop, milp = counts("proportional"), counts("milp")
    b1 = ax.bar(x - 0.2, prop, 0.4, label="proportional (Eq. 12)", color="#29335c")
    b2 = ax.bar(x + 0.2, milp, 0.4, label="integer programme", color="#f3a712")
    ax.bar_label(b1, fontsize=7)
    ax.bar_label(b2, fontsize=7)
    ax.set_xticks(x, names)
    ax.set_xlabel("fire")
    ax.set_ylabel("UAVs")
    ax.margins(y=0.12)
    failed = np.isnan(prop).all() or np.isnan(milp).all()
    ax.set_title(f"UAVs sent ({n_uavs} in all)" + (": allocation failed" if failed else ""),
                 fontsize=10)
    ax.legend(fontsize=7)
    fig.suptitle("Fig. 11: fire identification and control")
    return fig


def save_all(mission: MissionResult, out_dir: str | FilePath, dpi: int = 150,
             fmt: str = "png") -> list[FilePath]:
    """Write every figure of the mission into ``out_dir`` as ``fmt`` (png, pdf or svg; PDF
    and SVG are vector, ``dpi`` then only sets the raster parts such as the surfaces);
    returns the paths. On a DEM scenario Fig. 3 is the DEM's hillshade
    (``fig03_dem_hillshade``), else the paper's one mountain (``fig03_one_mountain``)."""
    check_figure_options(dpi, fmt)
    plt = _plt()
    out = FilePath(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sc = mission.scenario
    figs = {}
    if _dem(sc):
        figs["fig03_dem_hillshade"] = lambda: hillshade_figure(sc)
    else:
        figs["fig03_one_mountain"] = one_mountain_figure
    figs.update({
        "fig07_terrain_fires": lambda: terrain_figure(
            sc.terrain, sc.workspace, sc, f"Fig. 7: terrain and fire points ({sc.name})"),
        "fig08_paths_3d": lambda: paths_3d_figure(mission),
        "fig09_paths_top": lambda: paths_top_figure(mission),
        "fig10_convergence": lambda: convergence_figure(mission),
    })
    if mission.fires:
        figs["fig11_allocation"] = lambda: allocation_figure(mission.fires, mission.uavs,
                                                             sc.units)
    written = []
    for name, make in figs.items():
        assert name in FIGURE_NAMES, name  # the command removes stale figures by these names
        fig = make()
        written.append(save_figure(fig, out / f"{name}.{fmt}", dpi))
        plt.close(fig)
    return written
