"""The base install runs every sub-command: each library the packages import unguarded is a
core dependency in pyproject.toml (issue 8: ``fireswarm export`` died on pymap3d), no core
dependency is one nothing imports (issue 20: pymap3d), the Python floor is one the code and
its tests run on (tomllib: 3.11), and the experiment scripts run without their optional
extras."""

import ast
import re
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# distribution name -> import name, where they differ
IMPORT_NAME = {"dask[distributed]": "dask"}


def _names(deps: list[str]) -> set[str]:
    names = set()
    for d in deps:
        name = re.split(r"[<>=;\[ ]", d, maxsplit=1)[0].strip().lower()
        names.add(IMPORT_NAME.get(name, name).replace("-", "_"))
    return names


PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def _core() -> set[str]:
    return _names(PROJECT["project"]["dependencies"])


def _imported_by_the_packages() -> set[str]:
    tops = set()
    for f in [*ROOT.glob("swarm/**/*.py"), *ROOT.glob("trajopt/**/*.py")]:  # subpackages too
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Import):
                tops |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                tops.add(node.module.split(".")[0])
    return tops


def _guarded(tree: ast.AST) -> set[int]:
    """Line numbers of imports inside ``try: ... except ImportError`` (optional extras)."""
    lines = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Try) and any(
                h.type is not None and any(n in ast.unparse(h.type) for n in
                                           ("ImportError", "ModuleNotFoundError"))
                for h in node.handlers):
            for sub in node.body:
                for n in ast.walk(sub):
                    if isinstance(n, (ast.Import, ast.ImportFrom)):
                        lines.add(n.lineno)
    return lines


def test_every_unguarded_import_of_the_packages_is_a_core_dependency():
    core = _core() | {"swarm", "trajopt"}
    missing = []
    for f in sorted([*ROOT.glob("swarm/**/*.py"), *ROOT.glob("trajopt/**/*.py")]):
        tree = ast.parse(f.read_text())
        guarded = _guarded(tree)
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                mods = [node.module]
            else:
                continue
            for m in mods:
                top = m.split(".")[0]
                if top in sys.stdlib_module_names or top in core or node.lineno in guarded:
                    continue
                missing.append(f"{f.relative_to(ROOT)}:{node.lineno} imports {top}")
    assert not missing, missing
    assert any(f.parent.name == "spread" for f in ROOT.glob("swarm/**/*.py"))  # subpackages too


def test_spread_engines_are_extras_and_never_core():
    """The default spread engine, pyretechnics (EPL-2.0, a licence that lets the MIT core
    depend on the unmodified library), is a core dependency, so that the base install runs
    ``fireswarm monitor``; ForeFire (GPL-3.0-or-later) is never core, only the
    ``forefire`` extra and the test extra (run, never conveyed); each pinned to the release
    its adapter drives (docs/spread.md)."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    assert "pyretechnics==2024.11.7" in project["dependencies"]
    assert not any(d.startswith("forefire") for d in project["dependencies"])
    assert any(d.startswith("forefire==2.5.0") for d in extras["forefire"])
    assert any(d.startswith("forefire==2.5.0") for d in extras["test"])


# import names of core dependencies that are used without an import statement of their own
# name: solvers cvxpy/CasADi load by name (osqp, clarabel through cvxpy; highspy is imported)
INDIRECT = {"osqp"}


def test_every_core_dependency_is_imported_by_the_packages():
    unused = _core() - _imported_by_the_packages() - INDIRECT
    assert not unused, f"core dependencies nothing imports: {sorted(unused)}"
    test = _names(PROJECT["project"]["optional-dependencies"]["test"])
    assert "pymap3d" not in _core() and "pymap3d" in test  # the tests' independent geodesy
    assert "nbconvert" in test  # the notebooks' outputs: jupyter nbconvert --execute


def test_the_python_floor_is_the_one_the_code_needs():
    # the code and tests use tomllib (3.11+): the floor says so, ruff targets it, and this
    # machine (which runs the suite) is at or above it
    floor = PROJECT["project"]["requires-python"]
    assert floor == ">=3.11"
    assert PROJECT["tool"]["ruff"]["target-version"] == "py311"
    assert sys.version_info >= (3, 11)
    assert not any("tomli" in d for d in PROJECT["project"]["dependencies"])


BLOCK = "import sys\nfor m in ('tqdm', 'joblib'):\n    sys.modules[m] = None\n"


def test_allocation_crosscheck_runs_without_tqdm(tmp_path):
    code = BLOCK + ("import runpy\nsys.argv = ['allocation_crosscheck.py', '--quick', '--only', "
                    f"'table3,agreement', '--cases', '20', '--out', {str(tmp_path)!r}]\n"
                    "runpy.run_path('experiments/allocation_crosscheck.py', run_name='__main__')")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert "No module named" not in r.stderr and r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "summary.md").exists()


def test_pso_vs_refined_runs_without_tqdm_and_joblib(tmp_path):
    code = BLOCK + ("import runpy\nsys.argv = ['pso_vs_refined.py', '--scenarios', '0', "
                    f"'--jobs', '2', '--no-examples', '--out', {str(tmp_path)!r}]\n"
                    "runpy.run_path('experiments/pso_vs_refined.py', run_name='__main__')")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "one after another" in r.stderr and (tmp_path / "summary.md").exists()


def test_a_missing_core_dependency_fails_the_suite_not_skips_it():
    # issue 20: about 10 tests skipped when casadi, cvxpy, numba, rasterio or pyproj was
    # missing, so a broken install read as skips; importorskip is for the optional extras
    core = _core()
    skipped = [f"{f.name}: {m.group(1)}" for f in sorted((ROOT / "tests").glob("*.py"))
               for m in re.finditer(r"importorskip\(\s*[\"']([\w.]+)[\"']", f.read_text())
               if m.group(1).split(".")[0] in core]
    assert not skipped, skipped
