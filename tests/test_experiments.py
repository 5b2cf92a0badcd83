"""The experiment scripts run end to end (small sizes), as a user runs them."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "experiments"


def _load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_pso_vs_refined_runs_resumes_and_summarises(tmp_path, capsys):
    exp = _load("pso_vs_refined")
    out = tmp_path / "pvr"
    assert exp.main(["--scenarios", "0", "--jobs", "1", "--out", str(out), "--no-examples"]) == 0
    text = (out / "summary.md").read_text()
    assert "| multistart |" in text and "start->F1" in text
    assert (out / "gap_boxplot.png").stat().st_size > 5000
    rows = (out / "legs.csv").read_text().splitlines()
    assert len(rows) == 1 + 5 * len(exp.METHODS)
    first = (out / "cases" / "yan2024.json").stat().st_mtime_ns
    capsys.readouterr()
    assert exp.main(["--scenarios", "0", "--jobs", "1", "--out", str(out), "--no-examples"]) == 0
    assert "already done" in capsys.readouterr().out
    assert (out / "cases" / "yan2024.json").stat().st_mtime_ns == first  # skipped, not redone


def test_pso_vs_refined_on_a_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    exp = _load("pso_vs_refined")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        out = tmp_path / "dask"
        assert exp.main(["--scenarios", "0", "--dask", cluster.scheduler_address,
                         "--out", str(out), "--no-examples"]) == 0
    assert (out / "cases" / "yan2024.json").exists()


def test_reproduce_paper_writes_its_report(tmp_path):
    exp = _load("reproduce_paper")
    assert exp.main(["--seeds", "1", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "REPORT.md").read_text()
    assert "62" in text and "13.3" in text and "P5 F4->F5" in text
    assert (tmp_path / "fig08_paths_3d.png").exists()


def test_benchmark_quick_pso_section(capsys):
    bench = _load("benchmark")
    assert bench.main(["--only", "pso", "--quick"]) == 0
    assert "median over all legs" in capsys.readouterr().out


@pytest.mark.slow
def test_benchmark_prints_issue_12s_table_with_verdicts(capsys):
    bench = _load("benchmark")
    assert bench.main(["--only", "table", "--quick", "--scenarios", "1", "--ompl-legs", "1"]) == 0
    out = capsys.readouterr().out
    assert "issue 12: the table" in out and "| what" in out
    rows = [line for line in out.splitlines() if line.startswith("| ") and "what" not in line]
    assert len(rows) >= 8
    assert all(("met" in r) or ("not measured" in r) for r in rows)
    assert any("false-feasible" in r and "| 0 " in r for r in rows)


@pytest.mark.slow
def test_bench_spread_prints_the_rothermel_and_restart_tables(capsys):
    bench = _load("bench_spread")
    assert bench.main(["--only", "rothermel,restart", "--engines", "pyretechnics"]) == 0
    out = capsys.readouterr().out
    assert "| pyretechnics | FM1 | 7.10 |" in out and "| pyretechnics | GR2 | 7.10 |" in out
    assert "Jaccard from the perimeter" in out and "downhill" in out
    assert bench.main(["--only", "nope"]) == 2


def test_bench_energy_reports_legs_members_and_the_three_plans():
    """experiments/bench_energy.py on yan2024 (PSO only, 6 UAVs): one row per leg, each leg's
    mean power between the least level-flight power and hover plus the steepest climb's
    W v_z; the blind, aware and aware-in-wind plans side by side, none running dry."""
    from trajopt import Vehicle
    from trajopt.motion.energy import hover_power, power_model

    bench_energy = _load("bench_energy")
    lines = []
    rows = bench_energy.run(("yan2024",), refine="none", uavs=6, report=lines.append)
    legs = [r for r in rows if "leg" in r]
    runs = [r for r in rows if "run" in r]
    assert [r["leg"] for r in legs] == ["start->F1", "F1->F2", "F2->F3", "F3->F4", "F4->F5"]
    assert [r["run"] for r in runs] == ["blind", "aware", "aware+wind"]
    assert runs[0]["ratio"] == 1.0 and all(r["sent"] == 6 and not r["runs_dry"] for r in runs)
    assert any(x.startswith("aware+wind") for x in lines)
    v = Vehicle()
    m = power_model(v)
    lo = float(m.level(m.max_endurance_speed())) / v.drive_efficiency
    hi = hover_power(v) + v.weight * v.max_climb_rate / v.drive_efficiency
    for r in legs:
        assert lo <= 3600 * r["wh_calm"] / r["duration_calm_s"] <= hi, r
        assert r["wh_wind"] > 0 and 0 < r["battery_wind"] < 1


def test_bench_swarm_prints_its_table(capsys):
    # the issue-19 benchmark's yan2024 rows (small, PSO routes); the wide scenario and the
    # jacksboro command are its long part, run by hand
    bench = _load("bench_swarm")
    rows = bench.main(["--sizes", "6", "--wide-sizes", "--no-jacksboro", "--refine", "none",
                       "--jobs", "1"])
    out = capsys.readouterr().out
    assert len(rows) == 1 and rows[0]["uavs"] == 6 and rows[0]["conflicts"] == 0
    assert rows[0]["over_limits"] == 0 and rows[0]["breaches"] == 0 and "ms/UAV" in out
    # the issue's table, with its targets (none for 6 UAVs: separation and limits only)
    assert "| fleet | fires | scenario | where | conflicts | breaches | dispatch s | target " \
           "| met? |" in out
    assert "| 6 | 5 | yan2024 | joblib 1 | 0 | 0 |" in out and "| yes |" in out
    assert "time per UAV against fleet size, yan2024: 6: " in out


def test_bench_swarms_wide_world_is_a_valid_scenario():
    from swarm import load_scenario

    bench = _load("bench_swarm")
    sc = load_scenario(bench.wide_world(0, size=200.0, fires=6, uavs=40, bases=2, cell=2.0))
    assert len(sc.fires) == 6 and len(sc.fleet.base) == 2 and sc.fleet.size == 40
    # each fire at or above the surface the optimisers plan on (a point given `agl` above
    # the ground is lifted onto it, docs/model.md), so above the ground
    from trajopt.terrains.terrain import terrain_ground

    for f in sc.fires:
        assert f.position[2] >= sc.terrain.height(*f.position[:2]) - 1e-9
        assert f.position[2] > terrain_ground(sc.terrain, *f.position[:2])

