"""A monitored horizon on a DEM, shared by the view and export tests: the UTM ridge GeoTIFF
of `tests/dem_scene.py` with two of its fires spreading (GR2 under a 5 m/s west-south-west
wind; F2 lit one interval later), four members, 15 minutes replanned every 5, written by
`fireswarm monitor` itself (about 15 s)."""

import re
from pathlib import Path

from dem_scene import write_dem_scenario

SPREAD = """[fleet]
size = 4
separation = 5.0
assess_time = 10.0
[spread]
fuel = "GR2"
wind_speed = 5.0
wind_from = 250.0
horizon = 900.0
replan_interval = 300.0
window = 1500.0
[sensor]
fov = 60.0
altitude = 80.0
"""


def write_monitored(folder: Path) -> tuple[Path, Path]:
    """Write the scenario into ``folder``, monitor it; returns (mission.json, the DEM)."""
    from swarm.cli import main

    folder = Path(folder)
    text = write_dem_scenario(folder).read_text()
    head, *fires = text.split("[[fires]]")
    tail = "[planner]" + fires[-1].split("[planner]")[1]
    lit = []
    for i, f in enumerate(fires[:2]):  # the engine assesses them: no stated area/severity
        f = re.sub(r"(area|severity) = .*\n", "", f.split("[planner]")[0])
        lit.append(f"[[fires]]{f}ignition_time = {300.0 * i}\n")
    toml = folder / "spread.toml"
    toml.write_text(head + "".join(lit) + tail + SPREAD)
    out = folder / "out"
    assert main(["-q", "monitor", str(toml), "--out", str(out), "--seed", "1",
                 "--no-figures"]) == 0
    return out / "mission.json", folder / "dem.tif"
