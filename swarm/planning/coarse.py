"""Coarse-to-fine planning on large DEMs (docs/real-terrain.md).

On a grid of more than :data:`trajopt.terrains.terrain.LARGE` nodes (a 1-arc-second SRTM tile
cropped to a mission spanning tens of km holds ~10^7), planning as on a small grid costs minutes:
the PSO samples every leg at 4 points per feature (two cells), and CasADi builds the derivatives
of a spline with 10^7 coefficients. So:

* the PSO plans on a decimated grid (:meth:`trajopt.Heightmap.decimated`: every k-th node),
  with k chosen so that the coarse grid has at most :data:`COARSE_SIDE` nodes along its
  longer side; its path is then judged by the dense check on the full grid (the refinement
  repairs what the coarse grid did not see);
* the refiner works on the full-resolution grid with the workspace cut to the leg's
  corridor (the PSO path's box plus a margin), from the PSO's best path only; the corridor
  bounds the control points. The verdict is again the dense check on the full grid.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import replace
from typing import Any

import numpy as np

from trajopt import Environment, Workspace, check
from trajopt.base.result import SolverResult
from trajopt.base.status import Status

__all__ = ["COARSE_SIDE", "is_large", "pso_environment", "corridor_environment",
           "recheck"]

#: Longest side (nodes) of the decimated grid the PSO plans on.
COARSE_SIDE = 600

#: The decimated environment of each large one, (k, env), kept while the environment lives
#: (an Environment is frozen: the cache is not on it).
_COARSE: weakref.WeakKeyDictionary[Environment, tuple[int, Environment]] = (
    weakref.WeakKeyDictionary())


def is_large(env: Environment) -> bool:
    """A grid of more than :data:`trajopt.terrains.terrain.LARGE` nodes
    (:attr:`trajopt.terrains.terrain.Terrain.is_large`)."""
    return bool(env.terrain.is_large)


def pso_environment(env: Environment) -> Environment:
    """The environment the PSO plans in: ``env`` itself, or on a large grid ``env`` over the
    decimated grid (the same workspace, margin and flight envelope)."""
    if not is_large(env):
        return env
    t = env.terrain
    k = max(1, math.ceil(max(len(t.x), len(t.y)) / COARSE_SIDE))
    cached = _COARSE.get(env)
    if cached is None or cached[0] != k:
        cached = (k, env.replace(terrain=t.decimated(k)))
        _COARSE[env] = cached
    return cached[1]


def corridor_environment(env: Environment, paths: list[Any], margin: float | None = None
                         ) -> Environment:
    """The full-resolution environment with its workspace cut to the corridor of ``paths``
    (their box plus ``margin``, default max(20 cells, 5 % of the box's diagonal)): the same
    grid and surface (the NLP's CasADi form costs nothing per grid node,
    :meth:`trajopt.Heightmap.casadi`), the control points bounded to the corridor."""
    if not is_large(env):
        return env
    t = env.terrain
    pts = np.vstack([p.sample(256) for p in paths])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    m = margin if margin is not None else max(20.0 * t.cell, 0.05 * float(np.linalg.norm(
        hi[:2] - lo[:2])))
    wlo, whi = env.workspace.lo, env.workspace.hi
    box_lo = np.maximum(lo[:2] - m, wlo[:2])
    box_hi = np.minimum(hi[:2] + m, whi[:2])
    ws = Workspace((box_lo[0], box_lo[1], wlo[2]), (box_hi[0], box_hi[1], whi[2]))
    return env.replace(workspace=ws)


def recheck(env: Environment, result: Any) -> Any:
    """``result`` (a LegPlan or RefineResult) with its report from the dense check on the
    full grid ``env`` (the only verdict), and its verdict made to agree: a refinement that
    succeeded on the coarse grid or in the corridor but fails this check is
    ``success=False`` with status ``Dense_Check_Failed`` (a LegPlan's ``success`` follows
    its report already)."""
    rep = check(env, result.path)
    out = replace(result, report=rep)
    if isinstance(result, SolverResult) and result.success and not rep.feasible:
        out = replace(out, success=False, status=Status.DENSE_CHECK_FAILED,
                      message=f"{result.message}; on the full grid the path fails the dense "
                              f"check: {rep.summary()}")
    return out
