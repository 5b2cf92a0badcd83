"""The swarm's timeline as text and figures: Gantt chart, top view of all tracks, separation.

For a mission planned with ``dispatch=True`` (:mod:`swarm.fleet.dispatch`):

* :func:`timeline_text`  the per-fire table the command prints (locator arrival, assessment,
  members, first / last member on station) and the separation verdict;
* :func:`gantt`          the locator's legs and assessments and every member's flight over
  mission time (waiting, flying, on station; a departure delay hatched);
* :func:`top_view`       every track from above over the terrain, coloured by UAV;
* :func:`separation_plot` the minimum pairwise distance over all UAVs against time, with
  the required separation;
* :func:`save_timeline`  all three as PNG.
"""

from __future__ import annotations

from pathlib import Path as FilePath
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["gantt", "min_distance_series", "save_timeline", "separation_plot",
           "timeline_text", "top_view"]

Array = NDArray[np.float64]


def timeline_text(mission: Any) -> list[str]:
    """Lines: one row per fire in visiting order, then the separation verdict."""
    d = mission.dispatch
    head = ["fire", "locator arrives s", "assessed s", "UAVs", "first on station s",
            "covered s"]
    rows = []
    for name in [leg.target for leg in mission.legs]:
        fl = [f for f in d.flights if f.fire == name]
        rows.append([name, f"{d.arrivals[name]:.1f}", f"{d.assessed[name]:.1f}", str(len(fl)),
                     f"{min(f.arrive for f in fl):.1f}" if fl else "-",
                     f"{d.covered[name]:.1f}" if name in d.covered else "-"])
    w = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    fmt = lambda cells: "  ".join(c.rjust(w[i]) if i else c.ljust(w[i])  # noqa: E731
                                  for i, c in enumerate(cells))
    routes = {}
    for f in d.flights:
        routes[f.route] = routes.get(f.route, 0) + 1
    delayed = [f for f in d.flights if f.delay > 0]
    lines = [fmt(head), fmt(["-" * x for x in w])] + [fmt(r) for r in rows]
    lines.append(f"dispatch: {len(d.flights)} UAVs, routes "
                 + ", ".join(f"{k} {v}" for k, v in sorted(routes.items()))
                 + f"; {sum(f.hop for f in d.flights)} lifted over UAVs holding still"
                 + f"; {len(delayed)} wait on their pads (at most "
                 f"{max((f.delay for f in delayed), default=0.0):.2f} s); planned in "
                 f"{d.timings['total']:.2f} s")
    over = [f for f in d.flights if f.limits is not None and not f.limits.ok]
    if over:  # never by construction: every piece is timed within the limits and checked
        lines.append(f"limits: {len(over)} flights exceed the vehicle's limits: "
                     + "; ".join(f"uav{f.uav} {', '.join(f.limits.violations)}"
                                 for f in over[:5]))
    for g in d.grounded:
        lines.append(f"uav{g['uav']} stays on its pad: {g['reason']}")
    for name, why in (d.uncovered or {}).items():
        lines.append(f"{name} not covered: {why}")
    lines.append(d.separation.summary())
    return lines


def min_distance_series(tracks: list[Any], t: Array) -> Array:
    """Smallest distance between any two of ``tracks`` at each time of ``t``: ``(T,)``."""
    from scipy.spatial import cKDTree

    pos = np.stack([np.asarray(tr.position(t), float) for tr in tracks], axis=1)  # (T, n, 3)
    out = np.full(t.size, np.inf)
    for k in range(t.size):
        if pos.shape[1] < 2:
            break
        d, _ = cKDTree(pos[k]).query(pos[k], k=2)
        out[k] = float(d[:, 1].min())
    return out


def _fire_colours(names: list[str]) -> dict[str, Any]:
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("tab10")
    return {n: cmap(i % 10) for i, n in enumerate(names)}


#: The timeline figures' file names (without the format's suffix), as written.
TIMELINE_FIGURES = ("timeline_gantt", "timeline_tracks", "timeline_separation")


def gantt_size(rows: int) -> tuple[float, float]:
    """The Gantt chart's size in inches for ``rows`` (the members and the locator)."""
    return 11.0, max(3.5, 0.22 * rows + 1.5)


def gantt(mission: Any, ax: Any = None) -> Any:
    """Gantt chart: the locator's legs (grey) and assessments (hatched, per fire), then one
    row per member, sorted by fire and departure: waiting (thin), flying (fire's colour),
    on station (light); a departure delay is drawn hatched before take-off."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    d = mission.dispatch
    order = [leg.target for leg in mission.legs]
    col = _fire_colours(order)
    flights = sorted(d.flights, key=lambda f: (order.index(f.fire), f.depart, f.uav))
    n = len(flights) + 1
    if ax is None:
        _, ax = plt.subplots(figsize=gantt_size(n))
    y0 = n - 1
    t = 0.0
    for (t0, tr), leg in zip(d.locator.pieces, mission.legs):
        ax.barh(y0, tr.duration, left=t0, color="0.35", height=0.7)
        ax.barh(y0, d.assessed[leg.target] - d.arrivals[leg.target], left=d.arrivals[leg.target],
                color=col[leg.target], height=0.7, hatch="//", edgecolor="k", linewidth=0.3)
        ax.text(d.arrivals[leg.target], y0 + 0.45, leg.target, fontsize=7, va="bottom")
        t = max(t, d.assessed[leg.target])
    for y, f in zip(range(n - 2, -1, -1), flights):
        ax.barh(y, f.depart - f.delay, left=0, color="0.9", height=0.25)
        if f.delay > 0:
            ax.barh(y, f.delay, left=f.depart - f.delay, color="white", height=0.6,
                    hatch="xxx", edgecolor=col[f.fire], linewidth=0.3)
        ax.barh(y, f.arrive - f.depart, left=f.depart, color=col[f.fire], height=0.6)
        ax.barh(y, d.t_end - f.arrive, left=f.arrive, color=col[f.fire], alpha=0.25,
                height=0.6)
    for name in order:
        ax.axvline(d.assessed[name], color=col[name], lw=0.8, ls="--")
    ax.set_yticks(range(n))
    ax.set_yticklabels([f"uav{f.uav} ({f.fire})" for f in reversed(flights)] + ["locator"],
                       fontsize=6 if n > 30 else 8)
    if n > 60:
        ax.set_yticks([n - 1])
        ax.set_yticklabels(["locator"])
        ax.set_ylabel(f"{n - 1} members (sorted by fire, departure)")
    ax.set_xlim(0, d.t_end)
    ax.set_ylim(-1, n)
    ax.set_xlabel("mission time (s from the locator's take-off)")
    handles = [Patch(color="0.35", label="locator flying"),
               Patch(facecolor="white", edgecolor="k", hatch="//", label="assessment"),
               Patch(facecolor="white", edgecolor="k", hatch="xxx", label="departure delay"),
               Patch(color="0.7", alpha=0.3, label="on station")]
    handles += [Patch(color=col[x], label=f"to {x}") for x in order]
    ax.legend(handles=handles, fontsize=7, loc="lower left", ncol=2, framealpha=0.9)
    ax.set_title(f"{mission.scenario.name}: locator and {len(flights)} members "
                 f"({d.separation.summary().split(':')[0]})")
    return ax


def top_view(mission: Any, ax: Any = None) -> Any:
    """Every track from above over the terrain's contours, coloured by UAV; the locator in
    black; bases (squares), fires (stars) and stations (dots)."""
    import matplotlib.pyplot as plt

    d = mission.dispatch
    sc = mission.scenario
    if ax is None:
        _, ax = plt.subplots(figsize=(8, 7.5))
    ws = sc.workspace
    x = np.linspace(ws.lo[0], ws.hi[0], 200)
    y = np.linspace(ws.lo[1], ws.hi[1], 200)
    gx, gy = np.meshgrid(x, y)
    z = sc.terrain.height(gx, gy)
    ax.contourf(gx, gy, z, levels=20, cmap="Greys", alpha=0.55)
    ax.contour(gx, gy, z, levels=10, colors="0.5", linewidths=0.3)
    cmap = plt.get_cmap("turbo")
    n = max(len(d.flights), 1)
    for i, f in enumerate(d.flights):
        t, p = f.samples(0.2)
        ax.plot(p[:, 0], p[:, 1], color=cmap(i / n), lw=0.9, alpha=0.9)
        ax.plot(*f.station[:2], "o", color=cmap(i / n), ms=3)
    t, p = d.locator_samples(0.2)
    ax.plot(p[:, 0], p[:, 1], color="k", lw=2.0, label="locator")
    for f in sc.fires:
        ax.plot(*f.position[:2], "*", color="red", ms=12, mec="k")
        ax.annotate(f.name, f.position[:2], xytext=(4, 4), textcoords="offset points")
    bases = np.asarray(sc.fleet.base or (sc.start,))
    ax.plot(bases[:, 0], bases[:, 1], "s", color="blue", ms=8, mec="k", label="base")
    pads = np.asarray([f.pad for f in d.flights])
    if pads.size:
        ax.plot(pads[:, 0], pads[:, 1], ".", color="blue", ms=3, label="pads")
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, n - 1))
    plt.colorbar(sm, ax=ax, label="member UAV id", shrink=0.8)
    ax.set_xlim(ws.lo[0], ws.hi[0])
    ax.set_ylim(ws.lo[1], ws.hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel(f"x ({sc.units})")
    ax.set_ylabel(f"y ({sc.units})")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(f"{sc.name}: all tracks, top view")
    return ax


def separation_plot(mission: Any, ax: Any = None, dt: float = 0.05) -> Any:
    """Minimum pairwise distance over all UAVs (locator included) against mission time, with
    the required separation and the independent check's minimum."""
    import matplotlib.pyplot as plt

    from ..fleet.dispatch import fleet_tracks

    d = mission.dispatch
    if ax is None:
        _, ax = plt.subplots(figsize=(10, 3.8))
    t = np.arange(0.0, d.t_end + dt, dt)
    m = min_distance_series(list(fleet_tracks(d)), t)
    ax.plot(t, m, lw=0.9, label="min distance, any two UAVs")
    rep = d.separation
    ax.axhline(rep.required, color="red", ls="--", label=f"separation {rep.required:g}")
    ax.plot([rep.t_min], [rep.min], "v", color="k",
            label=f"check's min {rep.min:.3f} ({rep.pair[0]}-{rep.pair[1]})")
    ax.set_ylim(0, max(3 * rep.required, float(np.nanpercentile(m, 5)) * 1.5))
    ax.set_xlim(0, d.t_end)
    ax.set_xlabel("mission time (s)")
    ax.set_ylabel(f"distance ({mission.scenario.units})")
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(f"minimum pairwise distance: {rep.conflicts} conflicts "
                 f"(grid {rep.dt * 1e3:.1f} ms, bound {rep.bound:.3f})")
    return ax


def save_timeline(mission: Any, out_dir: str | FilePath, dpi: float = 150,
                  fmt: str = "png") -> list[FilePath]:
    """Write ``timeline_gantt``, ``timeline_tracks`` and ``timeline_separation`` (``fmt``:
    png, pdf or svg, at ``dpi``, as the paper's figures) to ``out_dir``; returns their
    paths."""
    import matplotlib.pyplot as plt

    from ..runtime.fileio import save_figure

    out = FilePath(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, fn in zip(TIMELINE_FIGURES, (gantt, top_view, separation_plot)):
        ax = fn(mission)
        fig = ax.figure
        fig.tight_layout()
        written.append(save_figure(fig, out / f"{name}.{fmt}", dpi))
        plt.close(fig)
    return written
