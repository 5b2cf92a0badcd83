"""The fireswarm command: mission, scenario show/export, errors as one line with status 2."""

import json
import subprocess
import sys

import pytest

from swarm.cli import main


def test_mission_writes_json_figures_and_a_table(tmp_path, capsys):
    assert main(["mission", "--out", str(tmp_path), "--seed", "3", "--refine", "none"]) == 0
    out = capsys.readouterr().out
    assert "P1 start->F1" in out and "min clear" in out and "settled" in out
    d = json.loads((tmp_path / "mission.json").read_text())
    assert d["seed"] == 3 and len(d["legs"]) == 5
    for name in ("fig03_one_mountain.png", "fig07_terrain_fires.png", "fig08_paths_3d.png",
                 "fig09_paths_top.png", "fig10_convergence.png", "fig11_allocation.png"):
        assert (tmp_path / name).stat().st_size > 10_000, name


def test_quiet_and_no_figures(tmp_path, capsys):
    assert main(["-q", "mission", "--out", str(tmp_path), "--no-figures"]) == 0
    assert capsys.readouterr().out == ""
    assert (tmp_path / "mission.json").exists()
    assert not list(tmp_path.glob("*.png"))


def test_assess_prints_table_3_with_both_allocations(capsys):
    assert main(["assess"]) == 0
    out = capsys.readouterr().out
    for row in ("F1      M1  11787   67    789729", "F5      M5  20207   80   1616560"):
        assert row in out
    assert main(["assess", "--uavs", "3", "--min-per-fire", "1"]) == 1
    assert "infeasible" in capsys.readouterr().out
    assert main(["assess", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["uavs"]["milp"] for r in rows] == [5, 3, 1, 1, 10]


def test_scenario_show_export_round_trip(tmp_path, capsys):
    assert main(["scenario", "show", "yan2024"]) == 0
    out = capsys.readouterr().out
    assert "M5: center [52.0, 85.0], height 80" in out and "F1: [44.0, 59.0, 30.0]" in out
    f = tmp_path / "paper.toml"
    assert main(["scenario", "export", "yan2024", "--out", str(f)]) == 0
    assert main(["scenario", "show", str(f)]) == 0
    assert "F5" in capsys.readouterr().out
    assert main(["scenario", "export", "yan2024", "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out)["name"] == "yan2024"


@pytest.mark.parametrize("text, match", [
    ("name = 'x'\n", "workspace: is required"),
    ("[workspace]\nlower=[0,0,0]\nupper=[10,10,10]\n[terrain]\nhills=[{center=[5,5],height=3,"
     "spread=[-1,1]}]\n[start]\nposition=[0,0,0]\n[[fires]]\nposition=[1,1,5]\n",
     r"terrain.hills\[0\].spread\[0\]: must be positive"),
])
def test_bad_scenario_is_one_line_on_stderr_with_status_2(tmp_path, capsys, text, match):
    import re

    f = tmp_path / "bad.toml"
    f.write_text(text)
    assert main(["mission", "--scenario", str(f), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("fireswarm: error: ")
    assert re.search(match, err)
    assert "Traceback" not in err


def test_console_script_exit_status_and_usage_errors(tmp_path):
    r = subprocess.run([sys.executable, "-m", "swarm.cli", "mission", "--scenario",
                        str(tmp_path / "nope.toml")], capture_output=True, text=True)
    assert r.returncode == 2 and "no file" in r.stderr and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "swarm.cli", "mission", "--refine", "magic"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "invalid choice" in r.stderr
    r = subprocess.run([sys.executable, "-m", "swarm.cli", "mission", "--uavs", "0",
                        "--out", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 2 and "uavs" in r.stderr
    r = subprocess.run([sys.executable, "-m", "swarm.cli", "mission", "--seed", "-1",
                        "--out", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 2 and "--seed" in r.stderr and "Traceback" not in r.stderr
