"""Nothing lost (issue 20): every file fireswarm writes goes through one atomic writer
(swarm.runtime.fileio.write_atomic: a unique temporary beside the target, fsync, rename, the umask's
mode, cleanup on any error, one line naming the user's path), input files are never
overwritten, a run's output folder never mixes two runs, and killed runs leave nothing that
stays. The commands are run on a small mission file written once per module."""

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import swarm.runtime.fileio
from swarm.cli import main
from swarm.runtime.fileio import OutputError, OutputFolder, stale_stages, write_atomic

FAST = ["--refine", "none", "--no-figures", "--no-dispatch"]
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def mission_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("m")
    assert main(["-q", "mission", "--out", str(out), *FAST]) == 0
    return out / "mission.json"


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else b"<dir>")
            for p in sorted(folder.rglob("*"))}


# --------------------------------------------------------------------------------------------
# the writer


def test_write_atomic_unique_temp_mode_and_old_file_kept_on_failure(tmp_path, monkeypatch):
    p = tmp_path / "a.plan"
    write_atomic(p, "one ✓")
    assert p.read_text(encoding="utf-8") == "one ✓"
    with pytest.raises(TypeError):
        write_atomic(p, 123)
    assert p.read_text(encoding="utf-8") == "one ✓" and os.listdir(tmp_path) == ["a.plan"]

    def full(fd):  # the data reached the file system, which then has no room for it
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(swarm.runtime.fileio.os, "fsync", full)
    with pytest.raises(OutputError) as e:
        write_atomic(p, "two" * 1000, "--out")
    assert str(e.value) == (f"--out: cannot write {str(p)!r}: no space left on the device; "
                            "free some space or write elsewhere (nothing was changed)")
    assert p.read_text(encoding="utf-8") == "one ✓" and os.listdir(tmp_path) == ["a.plan"]


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_files_follow_the_umask(tmp_path, mission_file, umask, mode):
    # issue 20: exports were written 0600 (mkstemp's mode) while mission.json was 0644
    old = os.umask(umask)
    try:
        write_atomic(tmp_path / "w.txt", "x")
        assert main(["-q", "export", str(mission_file), "--origin", "46,7,0", "--out",
                     str(tmp_path / "r.plan"), "--format", "plan"]) == 0
        assert main(["-q", "view", str(mission_file), "--out", str(tmp_path / "v.html")]) == 0
        assert main(["-q", "scenario", "export", "yan2024", "--out",
                     str(tmp_path / "s.toml")]) == 0
        assert main(["-q", "mission", "--out", str(tmp_path / "o"), *FAST]) == 0
    finally:
        os.umask(old)
    for name in ("w.txt", "r.plan", "v.html", "s.toml", "o/mission.json"):
        assert (tmp_path / name).stat().st_mode & 0o777 == mode, name


@pytest.mark.parametrize("how", ["tmpfs", "injected"])
def test_a_full_disk_during_view_leaves_nothing_and_says_so(tmp_path, mission_file, capsys,
                                                            monkeypatch, how):
    """Disk full while the view is written (issue 20: exit 2, "[Errno 28] No space left on
    device", and a partial v.html.tmp left): on a real 2 MB tmpfs (the view is 5 MB) where
    the test may mount one, and by a full-disk error injected at the write."""
    exp = tmp_path / "exp"
    exp.mkdir()
    if how == "tmpfs":
        if os.geteuid() != 0 or subprocess.run(
                ["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(exp)],
                capture_output=True).returncode != 0:
            pytest.skip("cannot mount a tmpfs here (needs root); the injected case runs")
    else:  # the data reached the file system, which then has no room for it
        def full(fd):
            raise OSError(errno.ENOSPC, "No space left on device")

        monkeypatch.setattr(swarm.runtime.fileio.os, "fsync", full)
    try:
        (exp / "v.html").write_text("the previous view")
        assert main(["view", str(mission_file), "--out", str(exp / "v.html")]) == 2
        err = capsys.readouterr().err
        assert err == (f"fireswarm: error: --out: cannot write {str(exp / 'v.html')!r}: no "
                       "space left on the device; free some space or write elsewhere "
                       "(nothing was changed)\n")
        assert sorted(os.listdir(exp)) == ["v.html"]
        assert (exp / "v.html").read_text() == "the previous view"
    finally:
        if how == "tmpfs":
            subprocess.run(["umount", str(exp)], check=True)


# --------------------------------------------------------------------------------------------
# inputs are never overwritten, links never followed


def test_view_refuses_to_overwrite_its_input(mission_file, capsys):
    # issue 20: `fireswarm view m.json --out m.json` replaced the mission by 5.7 MB of HTML
    before = mission_file.read_bytes()
    assert main(["view", str(mission_file), "--out", str(mission_file)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fireswarm: error: --out: ") and "is the input mission" in err
    assert mission_file.read_bytes() == before
    link = mission_file.parent / "link.json"  # the same file by another name
    os.link(mission_file, link)
    try:
        assert main(["view", str(link), "--out", str(mission_file)]) == 2
        assert mission_file.read_bytes() == before
    finally:
        link.unlink()


def test_a_planted_symlink_at_the_old_temporary_name_is_never_followed(tmp_path,
                                                                        mission_file):
    # issue 20: view wrote through the fixed name v.html.tmp, following a symlink planted there
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me")
    exp = tmp_path / "exp"
    exp.mkdir()
    (exp / "v.html.tmp").symlink_to(precious)
    assert main(["-q", "view", str(mission_file), "--out", str(exp / "v.html")]) == 0
    assert precious.read_text() == "keep me"
    assert (exp / "v.html").read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
    assert (exp / "v.html.tmp").is_symlink()  # left alone, not written through
    # and --out itself a symlink: the link is replaced by the file, its target untouched
    (exp / "w.html").symlink_to(precious)
    assert main(["-q", "view", str(mission_file), "--out", str(exp / "w.html")]) == 0
    assert precious.read_text() == "keep me" and not (exp / "w.html").is_symlink()


@pytest.mark.parametrize("out, words", [
    (lambda t: t, "is a folder; give the file to write"),
    (lambda t: t / "nope" / "r.plan", "no folder"),
])
def test_export_out_folder_errors_name_the_users_path(tmp_path, mission_file, capsys, out,
                                                      words):
    # issue 20: "[Errno 21] Is a directory: '.../.exp.z60i0jc_.tmp' -> 'exp'" and a temp path
    target = out(tmp_path)
    assert main(["export", str(mission_file), "--origin", "46,7,0", "--out", str(target)]) == 2
    err = capsys.readouterr().err
    named = target if target.is_dir() else target.parent
    assert err.startswith("fireswarm: error: --out: ") and err.count("\n") == 1
    assert repr(str(named)) in err and words in err and ".tmp" not in err
    assert sorted(os.listdir(tmp_path)) == []


# --------------------------------------------------------------------------------------------
# output folders


def test_a_run_leaves_its_folder_consistent(tmp_path, capsys):
    # issue 5 of issue 20: `mission --view` then `mission --seed 5 --no-figures` left the
    # seed-0 mission.html and figures beside the seed-5 mission.json
    out = tmp_path / "D"
    assert main(["-q", "mission", "--out", str(out), "--refine", "none", "--no-dispatch",
                 "--view"]) == 0
    names = sorted(os.listdir(out))
    assert "mission.html" in names and "fig08_paths_3d.png" in names
    (out / "notes.txt").write_text("mine")  # not an output of fireswarm: kept
    (out / "fig08_paths_3d.svg").write_text("an older run's, in another format")
    assert main(["-q", "mission", "--out", str(out), "--seed", "5", *FAST]) == 0
    assert sorted(os.listdir(out)) == ["mission.json", "notes.txt"]
    assert json.loads((out / "mission.json").read_text())["seed"] == 5


def test_stale_staging_folders_of_killed_runs_are_removed(tmp_path):
    out = tmp_path / "D"
    out.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    gone = out / f".fireswarm-{dead.pid}-1-abcd"  # a run killed with SIGKILL
    gone.mkdir()
    (gone / "mission.json").write_text("{}")
    mine = out / f".fireswarm-{os.getpid()}-{swarm.runtime.fileio._start_time(os.getpid())}-efgh"
    mine.mkdir()  # a live run's: kept
    legacy_old, legacy_new = out / ".fireswarm-oldstyle", out / ".fireswarm-young123"
    legacy_old.mkdir()
    legacy_new.mkdir()
    os.utime(legacy_old, (time.time() - 2 * 86400,) * 2)
    assert sorted(p.name for p in stale_stages(out)) == [gone.name, legacy_old.name]
    with OutputFolder(out) as folder:
        assert folder.stage.parent == out
    assert sorted(os.listdir(out)) == sorted([mine.name, legacy_new.name])


def test_a_run_killed_with_sigkill_is_cleaned_up_by_the_next(tmp_path):
    out = tmp_path / "D"
    proc = subprocess.Popen([sys.executable, "-m", "swarm.cli", "-q", "mission", "--out",
                             str(out), "--refine", "none", "--no-figures"], cwd=ROOT)
    deadline = time.time() + 120
    while time.time() < deadline and not (out.exists() and any(
            p.name.startswith(".fireswarm-") for p in out.iterdir())):
        time.sleep(0.05)
    time.sleep(0.5)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert any(p.name.startswith(".fireswarm-") for p in out.iterdir())
    assert main(["-q", "mission", "--out", str(out), *FAST]) == 0
    assert sorted(os.listdir(out)) == ["mission.json"]


def test_an_error_after_the_folder_was_made_leaves_no_empty_folder(tmp_path, capsys,
                                                                   monkeypatch):
    # issue 20: every exit-2 error found after --out was prepared left an empty out/ behind
    import swarm.strategy.mission

    def late(*a, **k):
        raise swarm.runtime.fileio.OutputError("--out: a late input error")

    monkeypatch.setattr(swarm.strategy.mission, "plan_mission", late)
    out = tmp_path / "a" / "b"
    assert main(["mission", "--out", str(out), *FAST]) == 2
    assert "a late input error" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()
    keep = tmp_path / "kept"
    keep.mkdir()
    assert main(["mission", "--out", str(keep), *FAST]) == 2
    assert keep.is_dir() and os.listdir(keep) == []  # a folder the user had: kept, emptied


def test_all_uavs_removes_the_files_of_a_larger_earlier_fleet(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["-q", "mission", "--out", str(out), "--refine", "none", "--no-figures",
                 "--uavs", "3"]) == 0
    src = out / "mission.json"
    fleet = tmp_path / "fleet"
    fleet.mkdir()
    (fleet / "uav25.plan").write_text("an earlier export's")
    (fleet / "notes.md").write_text("mine")
    assert main(["-q", "export", str(src), "--origin", "46,7,0", "--format", "plan",
                 "--all-uavs", str(fleet)]) == 0
    names = sorted(os.listdir(fleet))
    assert "uav25.plan" not in names and "notes.md" in names and "fleet.json" in names
    routes = json.loads((fleet / "fleet.json").read_text())["routes"]
    files = {r["file"] for r in routes} | {r["params"] for r in routes}  # each with its .params
    assert set(names) == files | {"fleet.json", "notes.md"}


def test_every_file_is_written_by_the_one_writer():
    """Issue 21, defect 7: export.py and mission.py each had their own ``write_atomic`` (one
    without ``encoding="utf-8"``); :func:`swarm.runtime.fileio.write_atomic` is the only one."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    defs = [str(p.relative_to(root)) for d in ("swarm", "trajopt")
            for p in sorted((root / d).rglob("*.py"))
            if re.search(r"^\s*def write_atomic\(", p.read_text(encoding="utf-8"), re.M)]
    assert defs == ["swarm/runtime/fileio.py"], defs
