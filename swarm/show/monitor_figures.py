"""The figures of ``fireswarm monitor`` (docs/monitor.md):

- ``isochrones``: the truth fire's perimeter every replan interval over the hillshade of
  the grid it burnt on, the forecast perimeters the swarm planned on, and the UAVs' tracks;
- ``observed_fraction``: the observed fraction of the truth perimeter against time;
- ``fire_allocation``: each fire's A_f(t) (forecast, geodesic) and the members on it.
"""

from __future__ import annotations

from pathlib import Path as FilePath
from typing import Any

import numpy as np

__all__ = ["MONITOR_FIGURES", "save_monitor_figures"]

MONITOR_FIGURES = ("isochrones", "observed_fraction", "fire_allocation")


def _isochrones(res: Any, ax: Any) -> None:
    from matplotlib.colors import LightSource

    land = res.landscape
    k = res.scenario.scale
    ls = LightSource(azdeg=315, altdeg=45)
    shade = ls.hillshade(land.elevation, vert_exag=2.0, dx=land.dx, dy=land.dy)
    x0, y0, x1, y1 = land.extent
    ax.imshow(shade, cmap="gray", origin="lower", extent=(x0, x1, y0, y1), alpha=0.9)
    sp = res.scenario.spread
    toa = np.minimum.reduce([np.where(np.isfinite(a), a, np.inf) for a in res.arrival.values()])
    t_end = sp.start_time + sp.horizon
    levels = sp.start_time + sp.replan_interval * np.arange(1, sp.cycles + 1)
    z = np.where(np.isfinite(toa) & (toa <= t_end), toa, t_end * 2 + 1.0)
    cs = ax.contour(land.x, land.y, z, levels=levels, cmap="autumn_r", linewidths=1.2)
    cb = ax.figure.colorbar(cs, ax=ax, shrink=0.8)
    cb.set_label("truth perimeter at t (s)")
    for per in res.local_perimeters:
        for g in per.values():
            for poly in getattr(g, "geoms", []):
                ax.plot(*poly.exterior.xy, color="tab:blue", lw=0.6, ls="--")
    t = np.linspace(0.0, sp.horizon, 600)
    for i, tr in enumerate(res.tracks):
        p = np.asarray(tr.position(t), float) * k
        inside = ((p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1))
        if inside.any():
            ax.plot(p[inside, 0], p[inside, 1], lw=0.5,
                    color="black" if i == 0 else "tab:cyan", alpha=0.7)
    ax.plot([], [], color="tab:blue", ls="--", lw=0.6, label="forecast perimeters (planned on)")
    ax.plot([], [], color="tab:cyan", lw=0.5, label="member tracks")
    ax.plot([], [], color="black", lw=0.5, label="locator")
    ax.legend(loc="lower left", fontsize=7)
    burnt = np.isfinite(toa) & (toa <= t_end)
    if burnt.any():  # the burnt area and its surroundings: half its size, at least 10 cells
        jj, ii = np.nonzero(burnt)
        bx, by = land.x[ii], land.y[jj]
        pad = max(0.5 * max(np.ptp(bx), np.ptp(by)), 10 * land.dx)
        x0, x1 = max(x0, bx.min() - pad), min(x1, bx.max() + pad)
        y0, y1 = max(y0, by.min() - pad), min(y1, by.max() + pad)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_title(f"{res.scenario.name}: truth perimeter every {sp.replan_interval / 60:g} min")


def save_monitor_figures(res: Any, out_dir: Any, dpi: float = 150,
                         baseline: Any = None) -> list[FilePath]:
    """Write the three figures as PNG into ``out_dir``; their paths. ``baseline``: another
    :class:`swarm.strategy.monitor.MonitorResult` (the static plan) drawn beside the observed
    fraction."""
    import matplotlib.pyplot as plt

    out = FilePath(out_dir)
    paths = []
    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    _isochrones(res, ax)
    paths.append(out / "isochrones.png")
    fig.savefig(paths[-1], dpi=dpi, bbox_inches="tight")
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 3.5))
    s = res.series
    ax.plot(np.asarray(s["t"]) / 60.0, s["observed_fraction"], color="tab:red",
            label=f"{res.mode} (mean {res.metrics['observed_fraction']:.2f})")
    for other in () if baseline is None else (baseline,):
        ax.plot(np.asarray(other.series["t"]) / 60.0, other.series["observed_fraction"],
                color="tab:gray", label=f"{other.mode} (mean "
                f"{other.metrics['observed_fraction']:.2f})")
    ax.set_ylim(0, 1)
    ax.set_xlabel("t (min)")
    ax.set_ylabel("observed fraction of the truth perimeter")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    paths.append(out / "observed_fraction.png")
    fig.savefig(paths[-1], dpi=dpi, bbox_inches="tight")
    plt.close(fig)

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    names = sorted({a["fire"] for c in res.cycles for a in c["assessments"]})
    for name in names:
        t = [c["time"] / 60 for c in res.cycles for a in c["assessments"] if a["fire"] == name]
        area = [a["area"] / 1e4 for c in res.cycles for a in c["assessments"]
                if a["fire"] == name]
        uavs = [c["allocation"].get(name, {}).get("uavs", 0) for c in res.cycles
                if any(a["fire"] == name for a in c["assessments"])]
        a1.plot(t, area, marker="o", label=name)
        a2.step(t, uavs, where="post", marker=".", label=name)
    a1.set_ylabel("A_f(t) (ha)")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    a2.set_ylabel("members allocated")
    a2.set_xlabel("t (min)")
    a2.grid(alpha=0.3)
    paths.append(out / "fire_allocation.png")
    fig.savefig(paths[-1], dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return paths
