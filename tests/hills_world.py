"""A scenario generator written for the tests, independent of ``swarm.random_scenario`` and
not tuned against the dispatch: worlds a new user might write, to judge the fleet's
guarantees (separation, limits, coverage) on scenarios the planner was not developed on.

Distribution of :func:`hills_world` (seeded by ``numpy.random.default_rng(seed)``):

* workspace ``[0, 100] x [0, 100] x [0, 100]`` (scenario units = metres, scale 1);
* 4-10 Gaussian hills (uniform count), centres uniform in ``[5, 95]^2``, heights uniform
  in 30-85, the two spreads each uniform in 3-12, on a base of 0;
* 3-6 fires (uniform count), each at a point uniform in ``[10, 90]^2``, 1-6 units
  (uniform) above the ground there; a draw whose fire would stand less than 10 units
  under the ceiling, or less than 8 units from an earlier fire, is drawn again (a fire
  must lie inside the workspace; two fires on one spot are one fire);
* the start on the ground at the origin; every other key the scenario default (the
  default ``[fleet]`` of 20 members at the start, the default vehicle and planner).
"""

from __future__ import annotations

from typing import Any

import numpy as np


def _height(hills: list[dict[str, Any]], x: float, y: float) -> float:
    z = 0.0
    for h in hills:
        (cx, cy), (sx, sy) = h["center"], h["spread"]
        z += h["height"] * np.exp(-((x - cx) / sx) ** 2 - ((y - cy) / sy) ** 2)
    return float(z)


def hills_world(seed: int, uavs: int | None = None) -> dict[str, Any]:
    """One scenario (a dict for :func:`swarm.load_scenario`) drawn from the module's law."""
    rng = np.random.default_rng(seed)
    hills = [{"center": [float(rng.uniform(5, 95)), float(rng.uniform(5, 95))],
              "height": float(rng.uniform(30, 85)),
              "spread": [float(rng.uniform(3, 12)), float(rng.uniform(3, 12))]}
             for _ in range(int(rng.integers(4, 11)))]
    fires: list[dict[str, Any]] = []
    n_fires = int(rng.integers(3, 7))
    while len(fires) < n_fires:
        x, y = (float(v) for v in rng.uniform(10, 90, 2))
        z = _height(hills, x, y) + float(rng.uniform(1, 6))
        if z > 90 or any(np.hypot(x - f["position"][0], y - f["position"][1]) < 8
                         for f in fires):
            continue
        fires.append({"name": f"F{len(fires) + 1}", "position": [x, y, z]})
    d: dict[str, Any] = {
        "name": f"hills-{seed}",
        "workspace": {"lower": [0.0, 0.0, 0.0], "upper": [100.0, 100.0, 100.0]},
        "terrain": {"kind": "gaussian_hills", "base": 0.0, "hills": hills},
        "start": {"position": [0.0, 0.0, _height(hills, 0.0, 0.0)]},
        "fires": fires,
    }
    if uavs is not None:
        d["fleet"] = {"size": int(uavs)}
    return d
