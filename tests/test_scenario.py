"""swarm.scenarios.scenario: the file contract of docs/scenario-format.md, validation, built-ins, random scenarios."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm import ScenarioError, builtin_names, load_scenario, random_scenario
from trajopt import GaussianHills, Heightmap

TABLE1 = {
    "centers": [(25, 45), (53, 27), (62, 36), (75, 75), (52, 85)],
    "heights": [67, 71, 37, 75, 80],
    "spreads": [(7, 8), (6, 5), (7, 9), (3, 3), (9, 9)],
    "fires": [(44, 59, 30), (42, 20, 35), (87, 45, 42), (25, 50, 48), (74, 73, 44)],
}


def test_yan2024_is_tables_1_and_2(paper):
    assert "yan2024" in builtin_names()
    t = paper.terrain
    assert isinstance(t, GaussianHills) and t.base == 0
    assert [h.center for h in t.hills] == TABLE1["centers"]
    assert [h.height for h in t.hills] == TABLE1["heights"]
    assert [h.spread for h in t.hills] == TABLE1["spreads"]
    assert [f.position for f in paper.fires] == TABLE1["fires"]
    assert [f.hill for f in paper.fires] == [0, 1, 2, 3, 4]
    assert paper.start == (0, 0, 0)
    assert paper.workspace.lower == (0, 0, 0) and paper.workspace.upper == (100, 100, 100)
    assert paper.planner.waypoints == 3 and paper.planner.clearance == 0.5


def test_toml_and_json_round_trip(paper, tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(paper.to_toml())
    assert load_scenario(f).to_dict() == paper.to_dict()
    j = tmp_path / "s.json"
    j.write_text(paper.to_json())
    assert load_scenario(j).to_dict() == paper.to_dict()
    assert load_scenario(paper.to_dict()).to_dict() == paper.to_dict()


def test_heightmap_scenario_loads(tmp_path):
    x = np.linspace(0, 50, 11)
    heights = (np.add.outer(np.zeros(11), np.zeros(11)) + 2.0).tolist()
    d = {"workspace": {"lower": [0, 0, 0], "upper": [50, 50, 40]},
         "terrain": {"kind": "heightmap", "x": x.tolist(), "y": x.tolist(), "heights": heights},
         "start": {"position": [0, 0, 2]}, "fires": [{"position": [40, 40, 3]}]}
    s = load_scenario(d)
    assert isinstance(s.terrain, Heightmap) and s.fires[0].name == "F1"
    f = tmp_path / "h.toml"
    f.write_text(s.to_toml())
    assert load_scenario(f).terrain.heights.shape == (11, 11)


def _base(paper):
    return json.loads(paper.to_json())


BAD = [
    (lambda d: d.update(colour="red"), "colour: unknown key"),
    (lambda d: d["terrain"]["hills"][0].update(spread=[0, 8]), r"terrain.hills\[0\].spread\[0\]: must be positive"),
    (lambda d: d["terrain"]["hills"][1].update(height=-3), r"terrain.hills\[1\].height: must be positive"),
    (lambda d: d["terrain"]["hills"][1].update(height="tall"), r"terrain.hills\[1\].height: must be a number"),
    (lambda d: d["terrain"]["hills"][1].update(center=[1, float("nan")]), r"center\[1\]: must be finite"),
    (lambda d: d["terrain"].update(base=float("inf")), "terrain.base: must be finite"),
    (lambda d: d.update(fires=[]), "fires: needs at least one fire"),
    (lambda d: d["fires"][2].update(position=[87, 145, 42]), r"fires\[2\].position: must lie inside the workspace"),
    (lambda d: d["fires"][3].update(position=[25, 45, 10]), r"fires\[3\].position: is under the terrain"),
    (lambda d: d["fires"][0].update(hill=9), r"fires\[0\].hill: must index terrain.hills"),
    (lambda d: d["fires"][0].update(hill=True), r"fires\[0\].hill: must be an integer"),
    (lambda d: d["fires"][0].update(wind=3), r"fires\[0\].wind: unknown key"),
    (lambda d: d["fires"][1].update(name="F1"), "duplicate fire name"),
    (lambda d: d["start"].update(position=[0, 0]), "start.position: must be a list of 3"),
    (lambda d: d["start"].update(position=[-1, 0, 0]), "start.position: must lie inside"),
    (lambda d: d["workspace"].update(upper=[100, 0, 100]), r"workspace.upper\[1\]: must exceed"),
    (lambda d: d["planner"].update(clearance=-1), "planner.clearance: must be >= 0"),
    (lambda d: d["planner"].update(preset="magic"), "planner.preset: unknown preset"),
    (lambda d: d["planner"].update(waypoints=0), "planner.waypoints: must be >= 1"),
    (lambda d: d["terrain"].update(kind="fractal"), "terrain.kind: unknown kind"),
    (lambda d: d.pop("start"), "start: is required"),
    (lambda d: d.update(scale=0), "scale: must be positive"),
    # issue 8: bounds named in the error instead of OverflowError / out of memory
    (lambda d: d["workspace"].update(upper=[1e308, 1e308, 1e308]), r"workspace.upper\[0\]: must be at most 1e\+09"),
    (lambda d: d["planner"].update(samples=20_000_000), "planner.samples: must be <= 100000"),
    (lambda d: d["planner"].update(particles=1_000_000_000), "planner.particles: must be <= 10000"),
    (lambda d: d["planner"].update(iterations=10**9), "planner.iterations: must be <= 100000"),
    (lambda d: d["planner"].update(waypoints=5000), "planner.waypoints: must be <= 50"),
    (lambda d: d["planner"].update(particles=10_000, samples=100_000), "planner.particles: x planner.samples"),
    (lambda d: d.update(fires=[{"position": [50, 50, 99]}] * 10_000), "fires: at most 100 fires"),
    # issue 20: the documented maximum of 1,000 fires did not finish in 120 s; now 100
    (lambda d: d.update(fires=[{"position": [50, 50, 99], "name": f"F{i}"} for i in range(101)]),
     "fires: at most 100 fires"),
    # issue 20: time, not memory: 1e12 path samples evaluated per leg
    (lambda d: d["planner"].update(particles=10_000, iterations=100_000),
     r"planner.iterations: planner.particles x planner.iterations x planner.samples = "),
    # issue 20: deep nesting in a value (the scenario's own validators recursed)
    (lambda d: d.update(name=_nested(200)), "nested deeper than 32 levels"),
    # units and scale tell one story
    (lambda d: d.update(units="m", scale=20), "units: 'm' is 1 m, but scale says 1 unit = 20 m"),
    (lambda d: d.update(units="km", scale=20), "units: 'km' is 1000 m"),
]


def _nested(n):
    v = []
    for _ in range(n):
        v = [v]
    return v


@pytest.mark.parametrize("mutate, match", BAD)
def test_bad_scenarios_fail_with_one_line_naming_the_key(paper, mutate, match):
    d = _base(paper)
    mutate(d)
    with pytest.raises(ScenarioError, match=match) as e:
        load_scenario(d)
    assert "\n" not in str(e.value)
    assert isinstance(e.value, ValueError)


def test_start_on_the_ground_is_accepted_and_slightly_below_refused(paper):
    d = _base(paper)
    z = float(paper.terrain.height(25, 50))
    d["fires"][0]["position"] = [25, 50, z - 1e-7]
    load_scenario(d)  # within the 1e-6 tolerance
    d["fires"][0]["position"] = [25, 50, z - 1e-2]
    with pytest.raises(ScenarioError, match="under the terrain by 0.01"):
        load_scenario(d)


def test_ground_tolerance_is_relative_and_the_point_is_put_on_the_ground():
    # issue 8: a start at z = 0 in a corner was "under the terrain (ground there is
    # 0.0001118)": a Gaussian tail, refused by an absolute 1e-6
    d = {"workspace": {"lower": [0, 0, 0], "upper": [100, 100, 100]},
         "terrain": {"hills": [{"center": [50, 50], "height": 80, "spread": [20, 20]}]},
         "start": {"position": [0, 0, 0]}, "fires": [{"position": [50, 50, 80]}]}
    s = load_scenario(d)
    ground = float(s.terrain.height(0, 0))
    assert 1e-4 < ground < 1e-3  # the tail is above the old 1e-6 slack ...
    assert s.start == (0.0, 0.0, ground)  # ... and the start is put on the ground
    from swarm.scenarios.scenario import ground_tolerance

    assert ground_tolerance(s.workspace) == pytest.approx(1e-3)  # 1e-5 x the 100 height
    d["workspace"]["upper"] = [100, 100, 1]  # a flat 1-unit box: the floor of 1e-6 holds
    d["terrain"]["hills"][0]["height"] = 0.5
    d["fires"][0]["position"] = [50, 50, 0.5]
    d["start"]["position"] = [0, 0, 0]
    assert ground_tolerance(load_scenario(d).workspace) == pytest.approx(1e-5)


def test_a_planned_leg_from_a_start_given_a_little_low_is_clear():
    from swarm.planning.planner import plan_leg

    d = {"workspace": {"lower": [0, 0, 0], "upper": [100, 100, 100]},
         "terrain": {"hills": [{"center": [50, 50], "height": 80, "spread": [20, 20]}]},
         "start": {"position": [0, 0, 0]}, "fires": [{"position": [20, 5, 3]}]}
    s = load_scenario(d)
    leg = plan_leg(s.environment, s.start, s.fires[0].position, "paper", seed=0)
    assert leg.feasible


def test_units_default_from_scale_and_lengths_in_metres():
    d = _base(load_scenario("yan2024"))
    d.pop("units")
    d["scale"] = 20.0
    s = load_scenario(d)
    assert s.units == "unit" and s.length_unit == "unit (= 20 m)"
    assert s.to_metres(289.83) == pytest.approx(5796.6)
    assert np.allclose(s.to_metres([1.0, 2.0]), [20.0, 40.0])
    d["units"] = "km"
    d.pop("scale")
    k = load_scenario(d)
    assert k.scale == 1000.0 and k.length_unit == "km (= 1000 m)"
    p = load_scenario("yan2024")
    assert p.units == "m" and p.length_unit == "m" and p.to_metres(3) == 3.0
    assert load_scenario(s.to_dict()).to_dict() == s.to_dict()


@pytest.mark.parametrize("bad, where", [
    ("2.0", r"terrain.heights\[1\]\[2\]: must be a number, got '2.0'"),
    (True, r"terrain.heights\[1\]\[2\]: must be a number, got True"),
])
def test_heightmap_numbers_are_numbers(bad, where):
    # issue 8: numpy turned "2.0" into 2.0 and True into 1.0
    x = [0.0, 50.0, 100.0]
    h = [[0.0, 0.0, 0.0], [0.0, 1.0, 2.0], [0.0, 0.0, 0.0]]
    h[1][2] = bad
    d = {"workspace": {"lower": [0, 0, 0], "upper": [100, 100, 100]},
         "terrain": {"kind": "heightmap", "x": x, "y": x, "heights": h},
         "start": {"position": [0, 0, 5]}, "fires": [{"position": [50, 50, 5]}]}
    with pytest.raises(ScenarioError, match=where):
        load_scenario(d)
    d["terrain"]["x"] = [0.0, "50", 100.0]
    d["terrain"]["heights"] = [[0.0] * 3] * 3
    with pytest.raises(ScenarioError, match=r"terrain.x\[1\]: must be a number"):
        load_scenario(d)


def test_toml_with_emoji_and_control_characters_round_trips(paper, tmp_path):
    d = _base(paper)
    d["name"] = "feu 🔥 de forêt"
    d["fires"][0]["name"] = "F1 🚨	DEL \"quoted\""
    s = load_scenario(d)
    f = tmp_path / "emoji.toml"
    f.write_text(s.to_toml(), encoding="utf-8")
    back = load_scenario(f)
    assert back.name == d["name"] and back.fires[0].name == d["fires"][0]["name"]
    assert back.to_dict() == s.to_dict()


def test_empty_spec_and_folders_are_refused(tmp_path):
    with pytest.raises(ScenarioError, match="scenario: empty name"):
        load_scenario("")
    with pytest.raises(ScenarioError, match="is a folder"):
        load_scenario(tmp_path)


def test_bad_files(tmp_path):
    with pytest.raises(ScenarioError, match="no file"):
        load_scenario(tmp_path / "missing.toml")
    f = tmp_path / "broken.toml"
    f.write_text("name = [unclosed")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(f)
    j = tmp_path / "broken.json"
    j.write_text("{")
    with pytest.raises(ScenarioError, match="not valid JSON"):
        load_scenario(j)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10**6))
def test_random_scenarios_are_valid_and_reproducible(seed):
    s = random_scenario(seed)
    assert 3 <= len(s.terrain.hills) <= 15 and 1 <= len(s.fires) <= 6
    assert s.to_dict() == random_scenario(seed).to_dict()
    for f in s.fires:
        x, y, z = f.position
        assert z >= float(s.terrain.height(x, y)) - 1e-6
        assert s.workspace.contains(np.asarray(f.position))
    # round trip through the file format
    assert load_scenario(s.to_dict()).to_dict() == s.to_dict()


def test_random_scenario_options():
    s = random_scenario(1, n_hills=12, n_fires=4, narrow=1.0)
    assert len(s.terrain.hills) == 12 and len(s.fires) == 4
    assert max(max(h.spread) for h in s.terrain.hills) <= 2.5
