"""Every default that more than one module uses, defined once (docs/model.md).

Change a default here and every function, class and command that offers it follows.
"""

from __future__ import annotations

__all__ = [
    "N_POINTS", "N_UAVS", "N_WAYPOINTS", "PSO_SAMPLES", "PSO_SEEDS", "LINE_OFFSETS",
    "MULTISTART_OFFSETS", "CLEARANCE", "PRESET", "PSO_ENGINE", "REFINE_STARTS",
]

#: Control points of the refiners' clamped cubic B-spline (incl. both endpoints).
N_POINTS = 24
#: The fleet size of the paper's mission (Table 3: 20 UAVs).
N_UAVS = 20
#: Free waypoints of a PSO path (the paper's T1..T3).
N_WAYPOINTS = 3
#: Penalty samples of the PSO objective (the paper's 100).
PSO_SAMPLES = 100
#: Clearance above the terrain (length units) and the PSO preset.
CLEARANCE = 0.5
PRESET = "paper"
#: Distinct PSO seeds (best path + distinct personal bests) refined per leg by the mission.
PSO_SEEDS = 4
#: Where the mission's refinement starts from: the PSO seeds, and a fan of lines lifted over
#: the terrain (swarm.planning.legs, swarm.strategy.options).
REFINE_STARTS = ("pso", "lines")
#: Lateral offsets (fractions of the leg's horizontal length) of the lifted-line starts
#: the mission may refine, and the wider fan of the best-known reference (multistart).
#: The wider lines (+-0.20, +-0.35) are needed: as a fallback only, 14 of the 143 legs of
#: experiments/pso_vs_refined.py's suite came out 0.5-35 % longer (docs/model.md).
LINE_OFFSETS = (0.0, 0.1, -0.1, 0.2, -0.2, 0.35, -0.35)
MULTISTART_OFFSETS = (0.0, 0.1, -0.1, 0.2, -0.2, 0.35, -0.35, 0.5, -0.5)
#: The PSO's engine (swarm.optimisers.pso and trajopt.LegObjective): "auto" runs compiled (numba)
# where : it is installed, "numpy" in array expressions. The compiled PSO leg is ~4.5x faster; numba
#: costs each fresh process ~0.3 s of import and first dispatch (docs/model.md, Speed). The
#: engines' objectives differ in the last bits, so a plan is bit-identical per seed within
#: one engine.
PSO_ENGINE = "auto"
