"""The layout shows the architecture: every import points down the layer table, none goes in
a circle (docs/architecture.md).

Every module of ``trajopt`` and ``swarm`` is parsed with :mod:`ast`; its imports are counted
wherever they stand (module level, inside functions and methods, relative ones resolved).
Only imports under ``if TYPE_CHECKING:`` are left out: annotations, never run.
"""

from __future__ import annotations

import ast
import re
from graphlib import CycleError, TopologicalSorter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The layers, lowest first: a module may import its own layer's modules and those of any
#: layer before its own, never one after. The same table is drawn in docs/architecture.md.
LAYERS = (
    "trajopt.base",         # errors, status, results, defaults, splines and paths; lazy façade
    "trajopt.terrains",     # terrains: hills, DEMs, GeoTIFF, posts
    "trajopt.feasibility",  # workspace, margin, envelope, environment, the dense check, routes
    "trajopt.cost",         # the leg's objective (Eqs. 2-10)
    "trajopt.refinement",   # the refiners (NLP, SCP), their options, registry, starts, restarts
    "trajopt.motion",       # vehicle, time parametrisation, trajectories, wind, energy
    "trajopt",              # the package façade
    "swarm.optimisers",     # PSO, ABC
    "swarm.runtime",        # Ctrl-C deferral, atomic files, joblib/dask workers
    "swarm.spread",         # fire spread models and fuels (self-contained)
    "swarm.scenarios",      # scenarios, their georeference, the grid their fires burn on
    "swarm.fires",          # fire assessment and the fleet's allocation
    "swarm.planning",       # the PSO leg planner, coarse-to-fine, the one leg pipeline, order
    "swarm.fleet",          # the members' dispatch, deconfliction, endurance, flight
    "swarm.strategy",       # MissionOptions, the mission file, plan_mission, preflight, monitor
    "swarm.exports",        # ground-station and autopilot files
    "swarm.show",           # figures, the timeline, the HTML view
    "swarm.cli",            # the command
    "swarm",                # the package façade
)
FACADES = ("trajopt", "swarm", "swarm.cli")


def modules() -> dict[str, tuple[Path, bool]]:
    """Every module name -> (file, is a package's ``__init__``)."""
    out = {}
    for pkg in ("trajopt", "swarm"):
        for f in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(f.relative_to(ROOT).with_suffix("").parts)
            is_pkg = parts[-1] == "__init__"
            out[".".join(parts[:-1] if is_pkg else parts)] = (f, is_pkg)
    return out


def _type_checking(node: ast.AST) -> bool:
    test = getattr(node, "test", None)
    return isinstance(node, ast.If) and (
        (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
        or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"))


def _imports(tree: ast.AST):
    """Every Import/ImportFrom under ``tree``, except those under ``if TYPE_CHECKING:``."""
    for node in ast.iter_child_nodes(tree):
        if _type_checking(node):
            yield from (n for n in node.orelse for n in _imports_of(n))
            continue
        yield from _imports_of(node)


def _imports_of(node: ast.AST):
    if isinstance(node, (ast.Import, ast.ImportFrom)):
        yield node
    else:
        yield from _imports(node)


def _own(name: str, mods: dict) -> str | None:
    while name and name not in mods:
        name = name.rpartition(".")[0]
    return name or None


def import_graph() -> dict[str, set[str]]:
    """Module -> the modules of ours it imports (``from P import m`` of a submodule ``m``
    counts as importing ``P.m``; the parents a module's import runs are not counted)."""
    mods = modules()
    graph: dict[str, set[str]] = {}
    for name, (f, is_pkg) in mods.items():
        deps: set[str] = set()
        for node in _imports(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                if node.level:
                    base = name.split(".") if is_pkg else name.split(".")[:-1]
                    base = base[: len(base) - node.level + 1]
                    src = ".".join(base + ([node.module] if node.module else []))
                else:
                    src = node.module
                targets = [f"{src}.{a.name}" if f"{src}.{a.name}" in mods else src
                           for a in node.names]
            for t in targets:
                own = _own(t, mods)
                if own is not None and own != name:
                    deps.add(own)
        graph[name] = deps
    return graph


def layer_of(module: str) -> int | None:
    best = None
    for i, layer in enumerate(LAYERS):
        if module == layer or (layer not in FACADES and module.startswith(layer + ".")):
            best = i
    return best


def test_every_module_is_in_a_layer():
    unplaced = sorted(m for m in modules() if layer_of(m) is None)
    assert not unplaced, f"modules in no layer of LAYERS: {unplaced}"


def test_every_import_points_down():
    up = []
    for m, deps in import_graph().items():
        for d in sorted(deps):
            lm, ld = layer_of(m), layer_of(d)
            if lm is None or ld is None or ld > lm:
                up.append(f"{m} ({LAYERS[lm] if lm is not None else '?'}) imports {d} "
                          f"({LAYERS[ld] if ld is not None else '?'})")
    assert not up, "imports that point up:\n" + "\n".join(up)


def test_no_import_circles():
    graph = import_graph()
    try:
        tuple(TopologicalSorter(graph).static_order())
    except CycleError as e:
        cycle = e.args[1]
        raise AssertionError(f"import circle: {' -> '.join(cycle)}") from None


def test_the_graph_sees_imports_inside_functions():
    """The parser counts an import inside a function (the kind that hid the circles)."""
    graph = import_graph()
    # swarm.fleet.dispatch imports the leg pipeline only inside functions
    assert "swarm.planning.legs" in graph["swarm.fleet.dispatch"]


def test_the_architecture_page_draws_the_same_layers():
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    block = text.split("<!-- layers -->")[1].split("<!-- /layers -->")[0]
    drawn = [m.group(1) for m in re.finditer(r"^\|\s*\d+\s*\|\s*`([\w.]+)`", block, re.M)]
    assert drawn == list(LAYERS)


def test_the_facades_load_every_public_name_through_one_mechanism():
    """``swarm`` and ``trajopt`` load their public names lazily by the one helper
    (:func:`trajopt.base.lazy.lazy_exports`); every name of ``__all__`` loads."""
    import swarm
    import trajopt
    from trajopt.base.lazy import lazy_exports

    for pkg in (swarm, trajopt):
        assert set(pkg.__all__) == set(pkg._LAZY)
        assert pkg.__getattr__.__qualname__ == lazy_exports.__qualname__ + ".<locals>.__getattr__"
        for name in pkg.__all__:
            assert getattr(pkg, name) is not None
            assert name in dir(pkg)


def test_every_subpackage_is_installed():
    """pyproject.toml lists the packages explicitly: a subpackage missing there would be left
    out of a wheel (and the installed command would fail on import)."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
                 ["tool"]["setuptools"]["packages"])
    found = {m for m, (_, is_pkg) in modules().items() if is_pkg}
    assert found == listed
