"""The fireswarm command: mission, scenario show/export, errors as one line with status 2."""

import json
import re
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
    assert main(["assess", "--uavs", "3", "--min-per-fire", "1"]) == 2  # issue 8: not 1
    assert "more than --uavs 3" in capsys.readouterr().err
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


# -- issue 8: what a new user hits ---------------------------------------------------------

import os  # noqa: E402
import signal  # noqa: E402
import time  # noqa: E402

import swarm.planning.legs  # noqa: E402

FAST = ["--refine", "none", "--no-figures"]


def _no_planning(monkeypatch):
    def boom(*a, **k):
        raise AssertionError("planning started before the input was checked")

    monkeypatch.setattr(swarm.planning.legs, "plan_leg", boom)


@pytest.mark.parametrize("where", ["before", "after"])
def test_verbose_shows_a_progress_line_per_leg(tmp_path, capsys, where):
    argv = ["mission", "--out", str(tmp_path), *FAST]
    argv = ["-v", *argv] if where == "before" else [*argv, "-v"]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "fireswarm: assessed 5 fires, allocated 20 UAVs" in err
    for i, leg in enumerate(["start -> F1", "F1 -> F2", "F2 -> F3", "F3 -> F4", "F4 -> F5"]):
        assert f"leg {i + 1}/5 {leg}: PSO " in err
    assert main(["mission", "--out", str(tmp_path), *FAST]) == 0  # not a terminal: quiet
    assert capsys.readouterr().err == ""
    assert main(["-q", "mission", "--out", str(tmp_path), *FAST]) == 0
    assert capsys.readouterr() == ("", "")


def test_quiet_and_verbose_together_are_refused(capsys):
    with pytest.raises(SystemExit) as e:
        main(["-q", "-v", "mission"])
    assert e.value.code == 2 and "exclude each other" in capsys.readouterr().err


def test_header_comes_before_the_planning(tmp_path):
    r = subprocess.run([sys.executable, "-m", "swarm.cli", "-v", "mission", "--out",
                        str(tmp_path), *FAST], stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, text=True)
    lines = r.stdout.splitlines()
    assert r.returncode == 0
    head = next(i for i, x in enumerate(lines) if x.startswith("fireswarm mission: yan2024"))
    first = next(i for i, x in enumerate(lines) if "leg 1/5" in x)
    assert head < first


def test_mission_shares_min_per_fire_with_assess(tmp_path, capsys):
    assert main(["mission", "--out", str(tmp_path), *FAST, "--min-per-fire", "2"]) == 0
    d = json.loads((tmp_path / "mission.json").read_text())
    assert d["min_per_fire"] == 2 and all(f["uavs"]["milp"] >= 2 for f in d["fires"])
    assert "get no UAV" not in capsys.readouterr().out
    assert main(["mission", "--out", str(tmp_path / "x"), *FAST, "--uavs", "6"]) == 0
    assert "note: F4 gets no UAV (--min-per-fire 1" in capsys.readouterr().out
    # infeasible: refused before planning, nothing written
    assert main(["mission", "--out", str(tmp_path / "new"), *FAST, "--min-per-fire", "5"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("fireswarm: error: --min-per-fire: 5 fires x 5 = 25")
    assert not (tmp_path / "new").exists()


def test_help_states_the_defaults_and_the_from_values(capsys):
    for cmd in ("mission", "assess"):
        with pytest.raises(SystemExit):
            main([cmd, "--help"])
        text = capsys.readouterr().out
        for opt in ("--uavs", "--min-per-fire", "--scenario"):
            block = text[text.index("\n  " + opt + " ") + 1:]
            block = block[:block.index("\n  -") if "\n  -" in block else len(block)]
            assert "(default:" in block.replace("\n", " ").replace("  ", " "), (cmd, opt)
    with pytest.raises(SystemExit):
        main(["mission", "--help"])
    text = capsys.readouterr().out
    assert "pso#k" in text and "line+0.10" in text and "saved %" in text
    assert "exit status" in text and "3 not safe: mission written but a" in text


def test_assess_infeasible_minimum_is_exit_2_on_stderr(capsys):
    assert main(["assess", "--min-per-fire", "5"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1
    assert err.startswith("fireswarm: error: --min-per-fire: 5 fires x 5 = 25 UAVs, more than "
                          "--uavs 20")


def test_mission_not_clear_exits_3_after_writing(tmp_path, capsys, monkeypatch):
    from swarm.planning.planner import plan_leg as real

    def unclear(*a, **k):  # the dense check refuses every PSO leg (as on a wall of peaks)
        import dataclasses

        p = real(*a, **k)
        return dataclasses.replace(p, report=dataclasses.replace(p.report, feasible=False))

    monkeypatch.setattr(swarm.planning.legs, "plan_leg", unclear)
    assert main(["mission", "--out", str(tmp_path), *FAST]) == 3
    out, err = capsys.readouterr()
    assert "SOME LEGS ARE NOT CLEAR" in out and "not clear: start->F1" in err
    j = json.loads((tmp_path / "mission.json").read_text())
    assert j["feasible"] is False
    # no clear route from the base to any fire either: every member stays on its pad, and
    # every fire says why (not an assignment error, exit 2)
    summary = j["dispatch_summary"]
    assert len(summary["grounded"]) == 20 and set(summary["uncovered"]) == \
        {"F1", "F2", "F3", "F4", "F5"}
    assert all(r == "no clear route to it from any base" for r in summary["uncovered"].values())


@pytest.mark.parametrize("make, word", [
    (lambda p: (p / "f").write_text("x") and p / "f", "is a file, not a folder"),
    (lambda p: (p / "g").write_text("x") and p / "g" / "sub", "cannot write in"),
    (lambda p: "  ", "empty folder name"),
])
def test_bad_out_is_refused_before_planning(tmp_path, capsys, monkeypatch, make, word):
    _no_planning(monkeypatch)
    out = make(tmp_path)
    assert main(["mission", "--out", str(out), *FAST]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fireswarm: error: --out: ") and word in err


def test_empty_scenario_name_is_an_error_not_the_current_folder(capsys):
    assert main(["mission", "--scenario", "", *FAST]) == 2
    assert "scenario: empty name" in capsys.readouterr().err


def test_fires_that_cannot_be_allocated_fail_before_planning(tmp_path, capsys, monkeypatch):
    _no_planning(monkeypatch)
    f = tmp_path / "flat.toml"
    f.write_text("[workspace]\nlower=[0,0,0]\nupper=[100,100,100]\n[terrain]\nhills=[]\n"
                 "[start]\nposition=[0,0,0]\n[[fires]]\nposition=[50,50,0]\n")
    assert main(["mission", "--scenario", str(f), "--out", str(tmp_path / "o"), *FAST]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fireswarm: error: fires: F_contrl = A_f x S_f is 0 for all 1 fires "
                          "(terrain.hills is empty)")


def test_total_length_is_shown_in_metres_with_scale(tmp_path, capsys, paper):
    d = paper.to_dict()
    d.pop("units")
    d["scale"] = 20.0
    f = tmp_path / "s20.json"
    f.write_text(json.dumps(d))
    assert main(["mission", "--scenario", str(f), "--out", str(tmp_path), *FAST]) == 0
    out = capsys.readouterr().out
    assert "lengths in unit (= 20 m)" in out
    line = next(x for x in out.splitlines() if x.startswith("total length"))
    units, metres = line.split()[2], line.split("= 20 m) = ")[1].split()[0]
    assert float(metres) == pytest.approx(20 * float(units), rel=1e-3)
    assert "saved %" not in out and "gap %" not in out  # no refinement: no such column
    # at 20 m per unit the members fly for minutes: the departure delays follow the
    # mission's time scale (a fixed 60 s left conflicts here), and the fleet is separated
    m = json.loads((tmp_path / "mission.json").read_text())
    assert m["separation"]["conflicts"] == 0


def test_refined_table_names_the_saving_not_a_gap(tmp_path, capsys):
    assert main(["mission", "--out", str(tmp_path), "--no-figures"]) == 0
    out = capsys.readouterr().out
    assert "saved %" in out and "gap %" not in out


def test_scenario_export_with_emoji_reads_back(tmp_path, capsys, paper):
    d = paper.to_dict()
    d["fires"][0]["name"] = "F1 \U0001f525"
    src = tmp_path / "e.json"
    src.write_text(json.dumps(d))
    out = tmp_path / "e.toml"
    assert main(["scenario", "export", str(src), "--out", str(out)]) == 0
    assert main(["scenario", "show", str(out)]) == 0
    assert "F1 \U0001f525" in capsys.readouterr().out


def test_save_uses_a_unique_temporary_and_leaves_none(tmp_path, monkeypatch, paper):
    from swarm.strategy.missionfile import MissionResult

    m = MissionResult(paper, 0, ())
    (tmp_path / "mission.json.tmp").mkdir()  # the old fixed name, taken (another run)
    m.save(tmp_path)
    assert json.loads((tmp_path / "mission.json").read_text())["seed"] == 0
    before = (tmp_path / "mission.json").read_text()

    def interrupted(self, samples=True):
        raise KeyboardInterrupt

    monkeypatch.setattr(MissionResult, "to_json", interrupted)
    with pytest.raises(KeyboardInterrupt):
        m.save(tmp_path)
    assert (tmp_path / "mission.json").read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mission.json", "mission.json.tmp"]
    assert oct((tmp_path / "mission.json").stat().st_mode & 0o777) != "0o600"


def test_ctrl_c_during_refinement_exits_130_and_keeps_the_previous_output(tmp_path):
    out = tmp_path / "out"
    assert main(["mission", "--out", str(out), "--refine", "none"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    # the child takes SIGINT as from a terminal, whatever this suite was started with (under
    # nohup, or as a background job, it is inherited ignored: the command rightly keeps that)
    proc = subprocess.Popen([sys.executable, "-m", "swarm.cli", "-v", "mission", "--out",
                             str(out)], stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                            text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    for line in proc.stderr:  # interrupt while the refiner works on leg 2
        if "leg 1/5" in line:
            break
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    rest = proc.stderr.read()
    assert proc.wait(timeout=120) == 130, rest
    assert "interrupted" in rest and "Traceback" not in rest
    after = {p.name: p.read_bytes() for p in out.iterdir()}
    assert after == before  # nothing of the interrupted run, no temporary left behind


def test_two_runs_into_one_folder_both_leave_a_whole_mission(tmp_path):
    cmd = [sys.executable, "-m", "swarm.cli", "-q", "mission", "--out", str(tmp_path), *FAST]
    procs = [subprocess.Popen(cmd + ["--seed", str(s)]) for s in (1, 2)]
    assert [p.wait(timeout=120) for p in procs] == [0, 0]
    assert json.loads((tmp_path / "mission.json").read_text())["seed"] in (1, 2)
    assert [p.name for p in tmp_path.iterdir()] == ["mission.json"]


def test_help_loads_no_solver_or_plotting_library():
    code = ("import sys, contextlib, io\nfrom swarm.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    try: main(['--help'])\n    except SystemExit: pass\n"
            "print(sorted(m for m in ('casadi', 'cvxpy', 'matplotlib') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.stdout.strip() == "[]", r.stderr


def test_progress_goes_to_a_terminal_without_asking(tmp_path):
    import pty

    master, slave = pty.openpty()
    r = subprocess.run([sys.executable, "-m", "swarm.cli", "mission", "--out", str(tmp_path),
                        *FAST], stdout=subprocess.DEVNULL, stderr=slave, timeout=120)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    err = b"".join(chunks).decode()
    assert r.returncode == 0 and "leg 5/5 F4 -> F5" in err


def test_read_only_out_is_refused_before_planning(tmp_path, capsys, monkeypatch):
    # (the tests may run as root, who can write anywhere: the refusal is simulated)
    import swarm.runtime.fileio

    def denied(*a, **k):
        raise PermissionError(13, "Permission denied")

    _no_planning(monkeypatch)
    monkeypatch.setattr(swarm.runtime.fileio.tempfile, "mkdtemp", denied)
    assert main(["mission", "--out", str(tmp_path), *FAST]) == 2
    err = capsys.readouterr().err
    assert err == f"fireswarm: error: --out: cannot write in {tmp_path}: Permission denied\n"


def test_unknown_preset_is_refused_before_planning(tmp_path, capsys, monkeypatch):
    _no_planning(monkeypatch)
    assert main(["mission", "--out", str(tmp_path / "o"), *FAST, "--preset", "magic"]) == 2
    assert "--preset: unknown preset 'magic' (choose from paper" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_scenario_export_into_a_folder_names_the_option(tmp_path, capsys):
    assert main(["scenario", "export", "yan2024", "--out", str(tmp_path)]) == 2
    assert "--out: " in capsys.readouterr().err
    assert main(["scenario", "export", "yan2024", "--out", str(tmp_path / "no" / "x.toml")]) == 2
    assert "--out: no folder" in capsys.readouterr().err


# -- issue 20 --------------------------------------------------------------------------------


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    out = capsys.readouterr().out
    assert e.value.code == 0 and re.match(r"fireswarm \d+\.\d+\.\d+ \(Python 3\.\d+", out)


@pytest.mark.parametrize("args, words", [
    (["--dpi", "100000"], "--dpi: need a number in [10, 1200], got 100000.0"),  # bad_alloc
    (["--dpi", "inf"], "--dpi: need a number in [10, 1200], got inf"),  # "NaN to integer"
    (["--dpi", "nan"], "--dpi: need a number in [10, 1200], got nan"),
    (["--dpi", "1e-9"], "--dpi: need a number in [10, 1200]"),
    (["--dpi", "1200", "--uavs", "1000"], "the Gantt chart of 1001 UAVs"),
])
def test_figure_options_are_checked_before_planning(tmp_path, capsys, monkeypatch, args, words):
    # issue 20: --dpi 100000 died of std::bad_alloc after planning, --dpi inf of a NaN cast
    _no_planning(monkeypatch)
    out = tmp_path / "o"
    assert main(["mission", "--out", str(out), "--refine", "none", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fireswarm: error: ") and words in err and err.count("\n") == 1
    assert not out.exists()


def test_scenario_files_are_read_within_bounds(tmp_path, capsys, monkeypatch):
    # issue 20: --scenario /dev/zero grew past 3 GB in 4 s; nesting died of RecursionError
    _no_planning(monkeypatch)
    assert main(["mission", "--scenario", "/dev/zero", "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err == ("fireswarm: error: zero: larger than the 64 MiB a file "
                                       "of this kind may be (is '/dev/zero' the right "
                                       "file?)\n")
    for name, text in (("deep.json", "[" * 100_000 + "]" * 100_000),
                       ("deep.toml", "name = " + "[" * 100_000 + "]" * 100_000 + "\n"),
                       ("name.json", '{"name": ' + "[" * 500 + "]" * 500 + "}")):
        (tmp_path / name).write_text(text)
        assert main(["mission", "--scenario", str(tmp_path / name), "--out",
                     str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert err == (f"fireswarm: error: {name}: lists or tables nested deeper than 32 "
                       "levels (a fireswarm file is a few levels deep)\n")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("cmd", ["export", "view"])
def test_mission_files_are_read_within_bounds(tmp_path, capsys, cmd):
    f = tmp_path / "m.json"
    extra = ["--origin", "46,7,0"] if cmd == "export" else []
    for text in ("[" * 100_000 + "]" * 100_000,
                 '{"schema": 2, "scenario": ' + "[" * 5000 + "]" * 5000 + ', "legs": []}'):
        f.write_text(text)
        assert main([cmd, str(f), *extra]) == 2
        assert capsys.readouterr().err == ("fireswarm: error: m.json: lists or tables nested "
                                           "deeper than 32 levels (a fireswarm file is a few "
                                           "levels deep)\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.json"]


def test_limits_are_refused_before_the_output_folder(tmp_path, capsys, monkeypatch, paper):
    # issue 20: each of these grew past 3 GB or ran past 90 s (after making out/)
    _no_planning(monkeypatch)
    cases = [
        (lambda d: d["fleet"].update(separation=1e-9),
         "fleet.separation: 1e-09 with vehicle.max_speed 12 m/s: the separation check samples "
         "every 8.33e-13 s"),
        (lambda d: d["fleet"].update(size=1_000_000), "fleet.size: at most 1,000 UAVs"),
        (lambda d: d["vehicle"].update(max_speed=1e9, cruise_speed=1e9),
         "vehicle.max_speed: must lie in [0.05, 343] m/s"),
        (lambda d: d["vehicle"].update(max_accel=1e-6), "vehicle.max_accel: must lie in"),
        (lambda d: d["planner"].update(clearance=99.5),
         "planner.clearance 99.5 + vehicle.tracking_margin 1 (planned with both): 100.5 does "
         "not fit under the ceiling"),
    ]
    for change, words in cases:
        d = paper.to_dict()
        change(d)
        f = tmp_path / "s.json"
        f.write_text(json.dumps(d))
        assert main(["mission", "--scenario", str(f), "--out", str(tmp_path / "o"),
                     "--refine", "none", "--no-figures"]) == 2
        err = capsys.readouterr().err
        assert err.startswith("fireswarm: error: s.json: ") and words in err, err
        assert err.count("\n") == 1 and not (tmp_path / "o").exists()


def test_an_internal_bug_is_a_traceback_and_exit_1_not_bad_input(monkeypatch, capsys):
    """Issue 21, defect 12: main mapped every ValueError/OSError/KeyError to "bad input"
    (exit 2, one line), so a bug of ours looked like the user's mistake."""
    import swarm.cli as cli
    from swarm.cli import EXIT_INTERNAL, EXIT_USAGE
    from swarm.scenarios.scenario import ScenarioError

    for bug in (KeyError("legs"), ValueError("operands could not be broadcast"),
                TypeError("'NoneType' object is not subscriptable")):
        def broken(args, bug=bug):
            raise bug

        monkeypatch.setattr(cli, "_cmd_scenario", broken)
        assert main(["scenario", "show"]) == EXIT_INTERNAL == 1
        err = capsys.readouterr().err
        assert "Traceback" in err and f"internal error ({type(bug).__name__})" in err
    for user in (ScenarioError("scenario: fires[0].position: need 3 numbers, got [1]"),
                 FileNotFoundError("no file x.toml")):
        def bad(args, user=user):
            raise user

        monkeypatch.setattr(cli, "_cmd_scenario", bad)
        assert main(["scenario", "show"]) == EXIT_USAGE
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err and str(user) in err



def test_every_error_class_of_bad_input_is_an_input_error():
    """Issue 21, defect 12: the error classes of dispatch, deconflict, parallel, export and
    timing were plain ValueErrors that the command listed one by one beside InputError (and
    the ``--dask`` import refusal was a bare ValueError, reported as a bug); every one is an
    :class:`trajopt.base.errors.InputError` now, and the command reports as bad input only
    InputError, its own option/output errors and the OS errors of a file the user named."""
    import errno

    import swarm.cli as cli
    from swarm.exports.export import ExportError
    from swarm.fleet.deconflict import DeconflictError
    from swarm.fleet.dispatch import DispatchError
    from swarm.runtime.parallel import SchedulerError
    from trajopt.base.errors import InputError
    from trajopt.motion.timing import TimingError

    for cls in (DeconflictError, DispatchError, ExportError, SchedulerError, TimingError):
        assert issubclass(cls, InputError), cls
    assert set(cli._user_errors()) == {InputError, cli.UsageError, cli.OutputError,
                                       *cli.USER_FILE_ERRORS}
    for bug in (ConnectionResetError("reset by peer"), OSError(errno.EIO, "I/O error"),
                BlockingIOError("resource temporarily unavailable")):
        assert not isinstance(bug, cli._user_errors()), bug
    for user in (FileNotFoundError("x.toml"), PermissionError("x.toml"),
                 IsADirectoryError("x.toml"), NotADirectoryError("a/x.toml")):
        assert isinstance(user, cli._user_errors()), user
