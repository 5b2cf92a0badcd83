"""The paper's figures, drawn with matplotlib: terrain (Figs. 3, 7), paths (Figs. 8-9),
convergence (Fig. 10) and fire assessment / allocation (Fig. 11).

Every function returns a ``matplotlib.figure.Figure`` (nothing is shown or saved unless
asked), so notebooks display them and the command saves them with :func:`save_all`. The
colour map runs from blue (low) to yellow (high), as the paper's.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path as FilePath
from typing import TYPE_CHECKING, Any

import numpy as np

from trajopt import GaussianHills, Hill, Workspace

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from .mission import MissionResult
    from .scenario import Scenario

__all__ = [
    "terrain_figure",
    "one_mountain_figure",
    "paths_3d_figure",
    "paths_top_figure",
    "convergence_figure",
    "allocation_figure",
    "save_all",
]

CMAP = "viridis"  # blue -> yellow, like the paper's MATLAB parula
LEG_COLOURS = ["#d62728", "#ff7f0e", "#e377c2", "#17becf", "#8c564b", "#9467bd", "#2ca02c"]


def _plt():
    import matplotlib.pyplot as plt  # headless machines fall back to Agg by themselves

    return plt


def _grid(terrain: Any, ws: Workspace, n: int = 161) -> tuple[np.ndarray, ...]:
    x = np.linspace(ws.lower[0], ws.upper[0], n)
    y = np.linspace(ws.lower[1], ws.upper[1], n)
    xx, yy = np.meshgrid(x, y)
    return xx, yy, terrain.height(xx, yy)


def _surface(ax: Any, terrain: Any, ws: Workspace, alpha: float = 1.0, n: int = 121) -> None:
    xx, yy, zz = _grid(terrain, ws, n)
    ax.plot_surface(xx, yy, zz, cmap=CMAP, linewidth=0, antialiased=True, alpha=alpha,
                    rcount=n, ccount=n)
    ax.set_xlim(ws.lower[0], ws.upper[0])
    ax.set_ylim(ws.lower[1], ws.upper[1])
    ax.set_zlim(ws.lower[2], ws.upper[2])
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("Z")


def _top(ax: Any, terrain: Any, ws: Workspace, fig: Any, colorbar: bool = True) -> None:
    xx, yy, zz = _grid(terrain, ws)
    cs = ax.contourf(xx, yy, zz, levels=24, cmap=CMAP)
    ax.contour(xx, yy, zz, levels=12, colors="k", linewidths=0.3, alpha=0.4)
    if colorbar:
        fig.colorbar(cs, ax=ax, shrink=0.85, label="Z")
    ax.set_xlim(ws.lower[0], ws.upper[0])
    ax.set_ylim(ws.lower[1], ws.upper[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")


def _mark_fires(ax: Any, scenario: Scenario, three_d: bool, labels: bool = True) -> None:
    pts = np.array([f.position for f in scenario.fires])
    st = np.asarray(scenario.start)
    if three_d:
        ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], marker="*", s=160, c="red",
                   edgecolors="k", depthshade=False, label="fire points", zorder=10)
        ax.scatter([st[0]], [st[1]], [st[2]], marker="s", s=70, c="white", edgecolors="k",
                   depthshade=False, label="start", zorder=10)
        if labels:
            for f in scenario.fires:
                ax.text(f.position[0], f.position[1], f.position[2] + 4, f.name, fontsize=9)
    else:
        ax.scatter(pts[:, 0], pts[:, 1], marker="*", s=170, c="red", edgecolors="k",
                   label="fire points", zorder=10)
        ax.scatter([st[0]], [st[1]], marker="s", s=70, c="white", edgecolors="k",
                   label="start", zorder=10, clip_on=False)
        if labels:
            for f in scenario.fires:
                ax.annotate(f.name, f.position[:2], xytext=(5, 5), textcoords="offset points",
                            fontsize=9, color="white", weight="bold")


def terrain_figure(terrain: Any, workspace: Workspace, scenario: Scenario | None = None,
                   title: str = "") -> Figure:
    """Front (3-D) and top view of a terrain, with fire points if a scenario is given
    (Fig. 3 for one mountain, Fig. 7 for the five)."""
    plt = _plt()
    fig = plt.figure(figsize=(12, 5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    _surface(ax, terrain, workspace)
    ax.view_init(elev=18, azim=-60)
    ax.set_title("(a) front view")
    ax2 = fig.add_subplot(1, 2, 2)
    _top(ax2, terrain, workspace, fig)
    ax2.set_title("(b) top view")
    if scenario is not None:
        _mark_fires(ax, scenario, True)
        _mark_fires(ax2, scenario, False)
        if isinstance(terrain, GaussianHills):
            for i, h in enumerate(terrain.hills):
                ax2.annotate(f"M{i + 1}", h.center, ha="center", va="center", fontsize=8,
                             color="k", alpha=0.8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def one_mountain_figure() -> Figure:
    """Fig. 3: the single mountain of Section 3.1 (z0 = 0, centre (40, 40), h = 40,
    spread (8, 8)) over 0..100."""
    t = GaussianHills((Hill((40, 40), 40, (8, 8)),))
    return terrain_figure(t, Workspace((0, 0, 0), (100, 100, 100)),
                          title="Fig. 3: one modelled mountain (Eq. 1)")


def _leg_paths(mission: MissionResult) -> list[tuple[Any, np.ndarray, np.ndarray | None]]:
    out = []
    for leg in mission.legs:
        seed = leg.pso.path.sample(400)
        ref = leg.refined.path.sample(400) if leg.refined is not None else None
        out.append((leg, seed, ref))
    return out


def paths_3d_figure(mission: MissionResult, elev: float = 28, azim: float = -62) -> Figure:
    """Fig. 8: the flight path in 3-D over the terrain (PSO seed dashed, refined solid)."""
    plt = _plt()
    sc = mission.scenario
    fig = plt.figure(figsize=(9, 7.5))
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    _surface(ax, sc.terrain, sc.workspace, alpha=0.55, n=90)
    for i, (leg, seed, ref) in enumerate(_leg_paths(mission)):
        c = LEG_COLOURS[i % len(LEG_COLOURS)]
        style = "--" if ref is not None else "-"
        ax.plot(*seed.T, style, color=c, lw=1.4 if ref is not None else 2.2,
                label=f"P{i + 1} PSO" if ref is not None else f"P{i + 1}", zorder=5)
        if ref is not None:
            ax.plot(*ref.T, "-", color=c, lw=2.4, label=f"P{i + 1} {mission.refine}", zorder=6)
        wp = leg.pso.path.waypoints
        ax.scatter(*wp.T, s=12, color=c, depthshade=False)
    _mark_fires(ax, sc, True)
    ax.view_init(elev=elev, azim=azim)
    ax.set_title("Fig. 8: UAV flight path locating the fire points")
    ax.legend(loc="upper left", fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def paths_top_figure(mission: MissionResult) -> Figure:
    """Fig. 9: top view of the flight path (PSO seed dashed, refined solid)."""
    plt = _plt()
    sc = mission.scenario
    fig, ax = plt.subplots(figsize=(8, 7))
    _top(ax, sc.terrain, sc.workspace, fig)
    for i, (leg, seed, ref) in enumerate(_leg_paths(mission)):
        c = LEG_COLOURS[i % len(LEG_COLOURS)]
        ax.plot(seed[:, 0], seed[:, 1], "--" if ref is not None else "-", color=c,
                lw=1.3 if ref is not None else 2.2,
                label=f"P{i + 1} PSO" if ref is not None else f"P{i + 1}")
        if ref is not None:
            ax.plot(ref[:, 0], ref[:, 1], "-", color=c, lw=2.3, label=f"P{i + 1} {mission.refine}")
        wp = leg.pso.path.waypoints
        ax.plot(wp[:, 0], wp[:, 1], "o", ms=3, color=c)
    _mark_fires(ax, sc, False)
    ax.set_title("Fig. 9: top view of the UAV flight path")
    ax.legend(loc="upper left", fontsize=7, ncol=2, framealpha=0.8)
    fig.tight_layout()
    return fig


def convergence_figure(mission: MissionResult) -> Figure:
    """Fig. 10: best fitness against iteration for each leg's PSO (settling marked)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 5))
    for i, leg in enumerate(mission.legs):
        h = leg.pso.result.history
        c = LEG_COLOURS[i % len(LEG_COLOURS)]
        ax.plot(np.arange(1, len(h) + 1), h, color=c, lw=1.8,
                label=f"Path{i + 1} ({leg.source}->{leg.target})")
        k = leg.pso.result.converged_at
        if 1 <= k <= len(h):
            ax.plot([k], [h[k - 1]], "o", color=c, ms=5)
    ax.set_xlabel("iteration")
    ax.set_ylabel("best fitness (length + penalty)")
    ax.set_yscale("log")
    ax.set_title(f"Fig. 10: optimal fitness against iteration (PSO preset '{mission.preset}'; "
                 "dots: settled)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def allocation_figure(rows: Sequence[dict[str, Any]], n_uavs: int) -> Figure:
    """Fig. 11: each fire's A_f, S_f, F_contrl (Eqs. 14-16) and its UAV count (Eq. 12).

    ``rows`` are the ``fires`` entries of ``mission.json`` (name, area, severity, control,
    probability, uavs.proportional, uavs.milp).
    """
    plt = _plt()
    names = [r["name"] for r in rows]
    x = np.arange(len(rows))
    fig, axes = plt.subplots(1, 4, figsize=(15, 4.2))
    for ax, key, label in zip(axes[:3], ("area", "severity", "control"),
                              ("fire area A_f (Eq. 14)", "severity S_f (Eq. 15)",
                               "F_contrl = A_f x S_f (Eq. 16)")):
        vals = [r[key] for r in rows]
        bars = ax.bar(x, vals, color="#e4572e")
        ax.bar_label(bars, labels=[f"{v:,.0f}" for v in vals], fontsize=7)
        ax.set_xticks(x, names)
        ax.set_title(label, fontsize=10)
    ax = axes[3]
    def counts(key: str) -> list[float]:  # a failed allocation has None counts
        return [np.nan if r["uavs"].get(key) is None else r["uavs"][key] for r in rows]

    prop, milp = counts("proportional"), counts("milp")
    b1 = ax.bar(x - 0.2, prop, 0.4, label="proportional (Eq. 12)", color="#29335c")
    b2 = ax.bar(x + 0.2, milp, 0.4, label="integer programme", color="#f3a712")
    ax.bar_label(b1, fontsize=7)
    ax.bar_label(b2, fontsize=7)
    ax.set_xticks(x, names)
    failed = np.isnan(prop).all() or np.isnan(milp).all()
    ax.set_title(f"UAVs sent ({n_uavs} in all)" + (": allocation failed" if failed else ""),
                 fontsize=10)
    ax.legend(fontsize=7)
    fig.suptitle("Fig. 11: fire identification and control")
    fig.tight_layout()
    return fig


def save_all(mission: MissionResult, out_dir: str | FilePath, dpi: int = 110) -> list[FilePath]:
    """Write every figure of the mission as PNG into ``out_dir``; returns the paths."""
    plt = _plt()
    out = FilePath(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sc = mission.scenario
    figs = {
        "fig03_one_mountain.png": one_mountain_figure,
        "fig07_terrain_fires.png": lambda: terrain_figure(
            sc.terrain, sc.workspace, sc, f"Fig. 7: mountains and fire points ({sc.name})"),
        "fig08_paths_3d.png": lambda: paths_3d_figure(mission),
        "fig09_paths_top.png": lambda: paths_top_figure(mission),
        "fig10_convergence.png": lambda: convergence_figure(mission),
    }
    if mission.fires:
        figs["fig11_allocation.png"] = lambda: allocation_figure(mission.fires, mission.uavs)
    written = []
    for name, make in figs.items():
        fig = make()
        fig.savefig(out / name, dpi=dpi)
        plt.close(fig)
        written.append(out / name)
    return written
