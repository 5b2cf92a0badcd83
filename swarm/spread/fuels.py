"""The standard surface fuel models by number and code: Anderson's 13 (1982) and Scott &
Burgan's 40 (2005), with their fuel-bed depths, which set the midflame wind.

Numbers are the ones LANDFIRE rasters and both engines use: 1-13 for Anderson's models
(codes ``FM1``-``FM13``), 101-204 for Scott & Burgan's (``GR1``-``SB4``), and 91, 92, 93,
98, 99 for the non-burnable classes (``NB1`` urban, ``NB2`` snow/ice, ``NB3`` agriculture,
``NB8`` open water, ``NB9`` bare ground). The engines carry the loads and surface-area-to-
volume ratios themselves; only the depth is needed here, for the wind adjustment factor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.base.errors import InputError

__all__ = ["FUEL_MODELS", "FuelModel", "fuel_grid", "fuel_number"]


@dataclass(frozen=True)
class FuelModel:
    """One standard fuel model: ``number``, ``code``, ``name``, fuel-bed ``depth`` (ft, as
    published) and whether it burns."""

    number: int
    code: str
    name: str
    depth_ft: float

    @property
    def burnable(self) -> bool:
        return self.depth_ft > 0.0


_TABLE = """\
1 FM1 1.0 short grass
2 FM2 1.0 timber grass and understory
3 FM3 2.5 tall grass
4 FM4 6.0 chaparral
5 FM5 2.0 brush
6 FM6 2.5 dormant brush, hardwood slash
7 FM7 2.5 southern rough
8 FM8 0.2 closed timber litter
9 FM9 0.2 hardwood litter
10 FM10 1.0 timber litter and understory
11 FM11 1.0 light logging slash
12 FM12 2.3 medium logging slash
13 FM13 3.0 heavy logging slash
91 NB1 0.0 urban or developed
92 NB2 0.0 snow or ice
93 NB3 0.0 agricultural
98 NB8 0.0 open water
99 NB9 0.0 bare ground
101 GR1 0.4 short, sparse dry climate grass
102 GR2 1.0 low load, dry climate grass
103 GR3 2.0 low load, very coarse, humid climate grass
104 GR4 2.0 moderate load, dry climate grass
105 GR5 1.5 low load, humid climate grass
106 GR6 1.5 moderate load, humid climate grass
107 GR7 3.0 high load, dry climate grass
108 GR8 4.0 high load, very coarse, humid climate grass
109 GR9 5.0 very high load, humid climate grass
121 GS1 0.9 low load, dry climate grass-shrub
122 GS2 1.5 moderate load, dry climate grass-shrub
123 GS3 1.8 moderate load, humid climate grass-shrub
124 GS4 2.1 high load, humid climate grass-shrub
141 SH1 1.0 low load dry climate shrub
142 SH2 1.0 moderate load dry climate shrub
143 SH3 2.4 moderate load, humid climate shrub
144 SH4 3.0 low load, humid climate timber-shrub
145 SH5 6.0 high load, dry climate shrub
146 SH6 2.0 low load, humid climate shrub
147 SH7 6.0 very high load, dry climate shrub
148 SH8 3.0 high load, humid climate shrub
149 SH9 4.4 very high load, humid climate shrub
161 TU1 0.6 low load dry climate timber-grass-shrub
162 TU2 1.0 moderate load, humid climate timber-shrub
163 TU3 1.3 moderate load, humid climate timber-grass-shrub
164 TU4 0.5 dwarf conifer with understory
165 TU5 1.0 very high load, dry climate timber-shrub
181 TL1 0.2 low load compact conifer litter
182 TL2 0.2 low load broadleaf litter
183 TL3 0.3 moderate load conifer litter
184 TL4 0.4 small downed logs
185 TL5 0.6 high load conifer litter
186 TL6 0.3 moderate load broadleaf litter
187 TL7 0.4 large downed logs
188 TL8 0.3 long-needle litter
189 TL9 0.6 very high load broadleaf litter
201 SB1 1.0 low load activity fuel
202 SB2 1.0 moderate load activity fuel or low load blowdown
203 SB3 1.2 high load activity fuel or moderate load blowdown
204 SB4 2.7 high load blowdown
"""


def _parse(table: str) -> dict[int, FuelModel]:
    out = {}
    for line in table.splitlines():
        num, code, depth, name = line.split(" ", 3)
        out[int(num)] = FuelModel(int(num), code, name, float(depth))
    return out


#: The 53 standard fuel models and the 5 non-burnable classes, by number.
FUEL_MODELS: dict[int, FuelModel] = _parse(_TABLE)
_BY_CODE = {m.code: m.number for m in FUEL_MODELS.values()}


def fuel_number(fuel: int | str) -> int:
    """The number of a fuel model given by number (``1``, ``102``) or code (``"FM1"``,
    ``"GR2"``, case-insensitive); ``ValueError`` naming the value otherwise."""
    if isinstance(fuel, str):
        key = fuel.strip().upper()
        if key in _BY_CODE:
            return _BY_CODE[key]
        if key.isdigit():
            fuel = int(key)
        else:
            raise InputError(f"fuel: unknown fuel model {fuel!r} (a number such as 102 or a "
                             f"code such as 'GR2' or 'FM1')")
    if isinstance(fuel, (bool, np.bool_)) or int(fuel) != fuel or int(fuel) not in FUEL_MODELS:
        raise InputError(f"fuel: unknown fuel model {fuel!r} (Anderson 1-13, Scott & Burgan "
                         f"101-204, non-burnable 91-93, 98, 99)")
    return int(fuel)


def fuel_grid(fuel: int | str | ArrayLike, shape: tuple[int, int]) -> NDArray[np.int32]:
    """A ``shape`` grid of fuel model numbers from one model (number or code) or a grid of
    numbers; ``ValueError`` naming the first unknown number."""
    if isinstance(fuel, (int, str, np.integer)):
        return np.full(shape, fuel_number(fuel), dtype=np.int32)
    arr = np.asarray(fuel)
    if arr.shape != shape:
        raise InputError(f"fuel: grid shape {arr.shape} does not match the elevation's {shape}")
    if not np.issubdtype(arr.dtype, np.number) or not np.all(np.isfinite(arr)):
        raise InputError("fuel: a grid must hold finite fuel model numbers")
    ints = arr.astype(np.int64)
    if np.any(ints != arr):
        raise InputError("fuel: a grid must hold whole fuel model numbers")
    for v in np.unique(ints):
        fuel_number(int(v))
    return ints.astype(np.int32)
