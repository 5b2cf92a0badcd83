"""The project's own docs (docs/): cited by the code, never a file outside the repository,
and numbers that agree between the README and the notebooks (issue 8, items 9-10)."""

import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCES = [p for d in ("swarm", "trajopt", "tests", "experiments", "notebooks")
           for p in (ROOT / d).rglob("*") if p.suffix in (".py", ".ipynb", ".toml")
           and p.name != "test_docs.py"]


def test_nothing_cites_files_outside_the_repository():
    # issue 20: "DESIGN's" (a file outside the repository) was still cited in timing.py,
    # trajectory.py and view.py
    bad = [f"{p.relative_to(ROOT)}: {m.group(0)}" for p in SOURCES
           for m in re.finditer(r"\bDESIGN\b|issue 3\b", p.read_text(encoding="utf-8"))]
    assert not bad, bad


def test_every_cited_doc_exists_and_the_three_formats_are_written():
    cited = {m for p in SOURCES for m in re.findall(r"docs/([\w.-]+\.md)",
                                                     p.read_text(encoding="utf-8"))}
    assert {"architecture.md", "scenario-format.md", "mission-json.md"} <= cited
    for name in cited:
        assert (ROOT / "docs" / name).stat().st_size > 1000, name


def test_scenario_doc_lists_every_planner_key_and_default():
    from swarm.scenarios.scenario import LIMITS, PlannerSettings

    text = (ROOT / "docs" / "scenario-format.md").read_text()
    for key in PlannerSettings.__dataclass_fields__:
        assert f"| `{key}` |" in text, key
    assert f"{LIMITS['fires']:,}" in text and "1e9" in text


def test_mission_doc_lists_every_top_level_key():
    from swarm.scenarios.scenario import load_scenario
    from swarm.strategy.missionfile import MissionResult

    keys = MissionResult(load_scenario("yan2024"), 0, ()).to_dict().keys()
    text = (ROOT / "docs" / "mission-json.md").read_text()
    for k in keys:
        assert f"| `{k}` |" in text, k


def _notebook_text(name):
    nb = json.loads((ROOT / "notebooks" / name).read_text())
    return "".join("".join(c["source"]) for c in nb["cells"])


def test_notebook_02_and_readme_agree_on_the_missions_legs_within_half_a_percent():
    # issue 8: README 138/143 (the current rule), notebook 02 said 142/143 (an older run)
    readme = (ROOT / "README.md").read_text()
    row = re.search(r"the mission's refinement.*?\*\*(\d+)/(\d+)\*\*", readme)
    note = re.search(r"multi-start best on (\d+) of (\d+) legs", _notebook_text(
        "02_pso_vs_refined.ipynb"))
    assert row and note and row.groups() == note.groups()


def test_docstring_references_point_at_the_definitions():
    """Issue 21, defect 10: nlp.py and scp.py sent the reader to ``trajopt.refinement.refine``, a module
    that only re-exports names. Every ``:mod:``/``:class:``/``:func:`` reference to a
    ``swarm``/``trajopt`` name in the code resolves; a module referred to is not a re-export
    module (it defines at least one of its callables); ``:class:``/``:func:`` through a
    submodule (not the package's public root) names the module that defines the object."""
    import importlib

    pat = re.compile(r":(mod|class|func):`~?((?:swarm|trajopt)\.[\w.]*\w)`")
    bad = []
    for p in sorted([*(ROOT / "swarm").rglob("*.py"), *(ROOT / "trajopt").rglob("*.py")]):
        for role, ref in pat.findall(p.read_text(encoding="utf-8")):
            parts = ref.split(".")
            for k in range(len(parts), 0, -1):
                try:
                    obj = importlib.import_module(".".join(parts[:k]))
                    break
                except ImportError:
                    continue
            where = f"{p.relative_to(ROOT)}: {ref}"
            try:
                for name in parts[k:]:
                    obj = getattr(obj, name)
            except AttributeError:
                bad.append(f"{where} does not resolve")
                continue
            if role == "mod":
                calls = [v for n, v in vars(obj).items() if not n.startswith("_")
                         and callable(v) and hasattr(v, "__module__")]
                if calls and not hasattr(obj, "__path__") and all(
                        v.__module__ != obj.__name__ for v in calls):
                    bad.append(f"{where} only re-exports names")
            elif k == len(parts) - 1 and "." in ".".join(parts[:k]):
                defined = getattr(obj, "__module__", None)
                if defined not in (None, ".".join(parts[:k])):
                    bad.append(f"{where} is defined in {defined}")
    assert not bad, bad


def test_the_pso_docstring_gives_the_paper_presets_velocity_clamp():
    """Issue 21, defect 10: the module text said 0.2 x span where the paper preset uses 0.1."""
    import swarm.optimisers.pso as pso

    said = re.search(r"``vmax = ([\d.]+) \* span``", pso.__doc__)
    assert said and float(said.group(1)) == pso.PRESETS["paper"].vmax_fraction
