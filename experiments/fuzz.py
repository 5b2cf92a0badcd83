"""Bad and edge inputs against the command's promise (issue 20): nothing lost, nothing hung,
nothing huge.

    python experiments/fuzz.py                  # every case (about 500; 20-40 min on 2 cores)
    python experiments/fuzz.py --fast           # the CI subset (about 45 cases, 1-2 min)
    python experiments/fuzz.py --only mission --list
    python experiments/fuzz.py --jobs 2 --timeout 120 --mem-gb 3 --json results.json -v

The cases are generated here, of the kinds the issue lists: scenario keys and values (every
key of the format with wrong types, NaN/inf, negative, zero, huge, tiny and unknown keys),
GeoTIFFs (truncated, damaged, rotated, without CRS, all nodata, huge and sparse, too fine a
cell), mission.json files for ``export`` and ``view`` (not JSON, deep nesting, wrong types,
unknown schemas, broken routes), command options (figure options, workers, --dask
addresses, output paths), deep nesting, huge sizes, signals (Ctrl-C, SIGKILL and a re-run,
concurrent runs) and, where this machine lets it mount a 2 MB tmpfs, a full disk.

Each case runs ``python -m swarm.cli ...`` of this tree in a fresh folder, in its own
process group, under an address-space cap (``resource.setrlimit(RLIMIT_AS)`` in the child,
``--mem-gb``, default 3) and a timeout (``--timeout``, default 120 s; the whole group is
killed after it), and is classified:

kept
    the input is bad and the command exits 2 with one line on stderr, ``fireswarm: error:
    ...``, naming the key or value the case expects (argparse's usage line may come
    before it), no traceback, and the folder exactly as it was (nothing written, nothing
    changed, no temporary or staging folder left); or the input is legitimately valid and
    the command succeeds (exit 0; 3 where a route may honestly be not clear) with its
    outputs whole and its inputs unchanged; or, for a signal, it exits 130 and leaves the
    previous outputs as they were;
broken
    anything else: a traceback, a timeout, the memory cap hit, an exit status or message
    that breaks the promise, a file written or lost.

It prints one line per broken case (every case with ``-v``) and the counts per kind, and
exits 1 when any case is broken. ``tests/test_fuzz.py`` runs the ``--fast`` subset.
"""

from __future__ import annotations

import argparse
import hashlib
import http.server
import json
import math
import os
import re
import resource
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
ORIGIN = "46.25,7.10,900"
QUICK = ["--refine", "none", "--no-figures", "--no-dispatch"]


# --------------------------------------------------------------------------------------------
# cases


@dataclass
class Step:
    """One run of the command: its arguments and, optionally, a signal sent to it when a line
    of its stderr matches ``at`` (or ``after`` seconds)."""

    argv: list[str]
    signal: int | None = None
    at: str | None = None
    after: float | None = None


@dataclass
class Case:
    """A case: files to write, how to run, what to expect.

    ``expect``: "error" (exit 2, one line naming ``key``), "ok" (exit in ``codes``, the
    ``outputs`` whole), "either" (an error that is kept, or a success), "interrupted" (exit
    130, the folder unchanged). ``steps`` run in order (the last is judged); ``concurrent``
    runs them at once (all must succeed)."""

    name: str
    kind: str
    steps: list[Step]
    expect: str = "error"
    key: str | None = None
    files: dict[str, Any] = field(default_factory=dict)
    setup: Callable[[Path], None] | None = None
    outputs: tuple[str, ...] = ()
    codes: tuple[int, ...] = (0,)
    fast: bool = False
    timeout: float | None = None
    concurrent: bool = False
    needs: str | None = None  # "tmpfs": skipped where a tmpfs cannot be mounted
    prepare: list[str] | None = None  # a run before the snapshot (the previous output)
    absent: tuple[str, ...] = ()  # what must not be there after a success (stale outputs)


def run(*argv: str, **kw: Any) -> list[Step]:
    return [Step(list(argv), **kw)]


# --------------------------------------------------------------------------------------------
# shared inputs, made once


class Assets:
    """The base scenario (the paper's, a fleet of 4), a base mission.json (planned by the
    command), a small DEM, made lazily in ``folder``."""

    def __init__(self, folder: Path, env: dict[str, str]) -> None:
        self.folder, self.env = folder, env
        self._mission: bytes | None = None
        self._dem: bytes | None = None
        self._lock = threading.Lock()
        sys.path.insert(0, str(ROOT))
        from swarm.scenarios.scenario import load_scenario

        d = load_scenario("yan2024").to_dict()
        d["fleet"]["size"] = 4
        self.scenario = d

    def scenario_json(self, d: dict[str, Any] | None = None) -> str:
        return json.dumps(self.scenario if d is None else d)

    def mutated(self, path: str, value: Any) -> dict[str, Any]:
        d = json.loads(json.dumps(self.scenario))
        _set(d, path, value)
        return d

    @property
    def mission(self) -> bytes:
        with self._lock:
            if self._mission is None:
                out = self.folder / "base-mission"
                r = subprocess.run([sys.executable, "-m", "swarm.cli", "-q", "mission", "--out",
                                    str(out), "--refine", "none", "--no-figures", "--uavs",
                                    "3"], env=self.env, capture_output=True, text=True,
                                   timeout=600)
                if r.returncode != 0:
                    raise SystemExit(f"fuzz: the base mission failed: {r.stderr[-2000:]}")
                self._mission = (out / "mission.json").read_bytes()
            return self._mission

    def mission_dict(self) -> dict[str, Any]:
        return json.loads(self.mission)

    @property
    def dem(self) -> bytes:
        with self._lock:
            if self._dem is None:
                self._dem = make_dem(self.folder / "dem.tif")
            return self._dem


def _set(d: Any, path: str, value: Any) -> None:
    """``d[path] = value`` for a path like ``terrain.hills[0].spread``; ``-`` deletes."""
    parts = re.findall(r"[^.\[\]]+|\[\d+\]", path)
    for p in parts[:-1]:
        d = d[int(p[1:-1])] if p.startswith("[") else d.setdefault(p, {})
    last = parts[-1]
    if last.startswith("["):
        d[int(last[1:-1])] = value
    elif value is _DELETE:
        d.pop(last, None)
    else:
        d[last] = value


_DELETE = object()

# the DEM's frame: UTM 16N near the Cumberland Mountains, 50 m cells
E0, N0, CRS, CELL, NDEM = 700000.0, 4000000.0, "EPSG:32616", 50.0, 200


def make_dem(path: Path, n: int = NDEM, cell: float = CELL, **kw: Any) -> bytes:
    import numpy as np
    import rasterio
    from rasterio.transform import from_origin

    rng = np.random.default_rng(0)
    y, x = np.mgrid[0:n, 0:n]
    z = 300 + 200 * np.exp(-((x - n / 2) ** 2 + (y - n / 2) ** 2) / (n / 4) ** 2)
    z = (z + 5 * rng.random((n, n))).astype(kw.pop("dtype", "float32"))
    with rasterio.open(path, "w", driver="GTiff", height=n, width=n, count=1, dtype=z.dtype,
                       crs=kw.pop("crs", CRS),
                       transform=kw.pop("transform", from_origin(E0, N0 + n * cell, cell, cell)),
                       **kw) as dst:
        dst.write(z, 1)
    return path.read_bytes()


def latlon(x: float, y: float) -> list[float]:
    from pyproj import Transformer

    lon, lat = Transformer.from_crs(CRS, "EPSG:4326", always_xy=True).transform(E0 + x, N0 + y)
    return [lat, lon]


def dem_scenario(file: str = "dem.tif", terrain: str = "", units: str = 'units = "m"\n',
                 a: tuple[float, float] = (3000.0, 3000.0),
                 b: tuple[float, float] = (7000.0, 6500.0), extra: str = "") -> str:
    return (f'name = "dem"\n{units}[terrain]\nkind = "geotiff"\nfile = "{file}"\n{terrain}'
            f'[planner]\nclearance = 20.0\n{extra}[start]\nlatlon = {latlon(*a)}\n'
            f'[[fires]]\nname = "F1"\nlatlon = {latlon(*b)}\nagl = 20.0\narea = 10000.0\n'
            'severity = 3.0\n')


# --------------------------------------------------------------------------------------------
# the generators


TYPE_BAD = [("string", "abc"), ("bool", True), ("null", None), ("list", []),
            ("table", {"a": 1})]
NUM_EDGE = [("nan", math.nan), ("inf", math.inf), ("-inf", -math.inf), ("-1", -1.0),
            ("0", 0.0), ("1e308", 1e308), ("tiny", 1e-300), ("10**20", 10 ** 20)]

#: Scenario keys and their valid numeric range: (lo, hi, lo_open, integer).
NUMERIC = {
    "scale": (0.0, 1e9, True, False),
    "terrain.base": (-1e9, 1e9, False, False),
    "terrain.hills[0].height": (0.0, 1e9, True, False),
    "fires[0].area": (0.0, 1e9, True, False),
    "fires[0].severity": (0.0, 1e9, True, False),
    "fires[0].hill": (0, 4, False, True),
    "planner.clearance": (0.0, 98.0, False, False),
    "planner.clearance_ramp": (0.0, 1e9, True, False),
    "planner.waypoints": (1, 50, False, True),
    "planner.particles": (2, 10_000, False, True),
    "planner.iterations": (1, 100_000, False, True),
    "planner.samples": (10, 100_000, False, True),
    "vehicle.max_speed": (10.0, 343.0, False, False),    # >= the default cruise 10
    "vehicle.cruise_speed": (0.05, 12.0, False, False),  # <= the default max 12
    "vehicle.max_accel": (0.05, 100.0, False, False),
    "vehicle.max_climb_rate": (0.1, 343.0, False, False),
    "vehicle.max_descent_rate": (0.1, 343.0, False, False),
    "vehicle.tracking_margin": (0.0, 97.0, False, False),
    "vehicle.min_speed": (0.0, 0.0, False, False),       # a multirotor's is 0
    "vehicle.min_turn_radius": (0.0, 0.0, False, False),
    "fleet.size": (1, 1000, False, True),
    "fleet.separation": (0.0, 1e9, True, False),
    "fleet.assess_time": (0.0, 1e9, False, False),
}
VECTORS = {
    "workspace.lower": 3, "workspace.upper": 3, "start.position": 3, "fires[0].position": 3,
    "terrain.hills[0].center": 2, "terrain.hills[0].spread": 2, "geo.origin": 3,
}
VEC_BAD = [("short", [1.0]), ("strings", ["a", "b", "c"]), ("nan", [math.nan] * 3),
           ("huge", [1e308] * 3), ("nested", [[0, 0, 0]] * 3), ("string", "abc"),
           ("null", None), ("bools", [True, False, True])]
STRINGS = {"name": True, "units": True, "fires[0].name": True, "planner.preset": False,
           "vehicle.kind": False, "terrain.kind": False}


def _in_range(v: Any, spec: tuple[float, float, bool, bool]) -> bool:
    lo, hi, lo_open, integer = spec
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return False
    if integer and not isinstance(v, int):
        return False
    return (v > lo if lo_open else v >= lo) and v <= hi


def _key_re(path: str) -> str:
    return re.escape(path)


def scenario_cases(a: Assets) -> list[Case]:
    out: list[Case] = []

    def case(name: str, d: dict[str, Any] | str | bytes, expect: str, key: str | None,
             fast: bool = False, args: tuple[str, ...] = tuple(QUICK), suffix: str = ".json",
             timeout: float | None = None) -> None:
        text = d if isinstance(d, (str, bytes)) else json.dumps(d)
        out.append(Case(f"scenario {name}", "scenario",
                        run("mission", "--scenario", f"s{suffix}", "--out", "out", *args),
                        expect, key, files={f"s{suffix}": text}, fast=fast,
                        outputs=("out/mission.json",) if expect != "error" else (),
                        timeout=timeout, codes=(0, 3)))

    for path, spec in NUMERIC.items():
        disp = path.startswith("fleet.")
        args = ("--refine", "none", "--no-figures") if disp else tuple(QUICK)
        for label, v in TYPE_BAD[:3] + NUM_EDGE + [("int", 3), ("half", 0.5)]:
            ok = _in_range(v, spec)
            if path == "fleet.separation" and ok and v > 10:  # pads spaced 1.5 x it: no room
                ok = False
            expect = "either" if ok else "error"
            case(f"{path} = {label}", a.mutated(path, v), expect,
                 None if ok else _key_re(path.split("[")[0].split(".")[0]) + ".*",
                 fast=(label == "nan" and path in ("scale", "vehicle.max_accel")), args=args)
    for path in VECTORS:
        for label, v in VEC_BAD:
            case(f"{path} = {label}", a.mutated(path, v), "error",
                 _key_re(path.split("[")[0].split(".")[0]) + ".*")
    for path, free in STRINGS.items():
        for label, v in [("empty", ""), ("number", 7), ("null", None), ("list", ["a"]),
                         ("control chars", "a\x00\x1b[31mb"), ("long", "x" * 100_000),
                         ("separators", "../../etc/passwd"), ("html", "<script>alert(1)</script>")]:
            valid = free and isinstance(v, str) and v != ""
            case(f"{path} = {label}", a.mutated(path, v), "either" if valid else "error",
                 None if valid else _key_re(path.split("[")[0].split(".")[0]) + ".*")
    for table in ("", "terrain.", "workspace.", "start.", "fires[0].", "planner.", "vehicle.",
                  "fleet.", "geo."):
        case(f"unknown key in [{table or 'top'}]",
             a.mutated(f"{table}colour" if table else "colour", "red"), "error",
             r"colour: unknown key", fast=table == "vehicle.")
    # whole-table replacements
    for path, v in [("terrain", "flat"), ("fires", "F1"), ("fires", []), ("fires", [1, 2]),
                    ("vehicle", []), ("fleet", "x"), ("planner", None), ("start", [0, 0, 0]),
                    ("terrain.hills", {"a": 1}), ("fleet.base", []),
                    ("fleet.base", [[0, 0, 0], [0, 0, 0]])]:
        case(f"{path} = {json.dumps(v)}", a.mutated(path, v), "error",
             _key_re(path.split(".")[0]) + ".*")
    for path in ("workspace", "terrain", "start", "fires"):
        case(f"{path} missing", a.mutated(path, _DELETE), "error", _key_re(path) + ".*")
    # files that are not scenarios
    case("not JSON", "{not json", "error", r"s\.json: not valid JSON", fast=True)
    case("not TOML", "name = [unclosed", "error", r"s\.toml: not valid TOML", suffix=".toml")
    case("empty JSON", "", "error", r"s\.json: not valid JSON")
    case("a list", "[1, 2]", "error", r"top level must be a table")
    case("latin-1 bytes", b'name = "caf\xe9"\n', "error", r"s\.toml: not a UTF-8 text file",
         suffix=".toml")
    out.append(Case("scenario binary garbage", "scenario",
                    run("mission", "--scenario", "s.toml", "--out", "out", *QUICK), "error",
                    r"s\.toml: not a UTF-8 text file", files={"s.toml": bytes(range(256)) * 8}))
    # valid edge scenarios: they must plan
    d = a.mutated("planner.clearance", 0.0)
    case("zero clearance plans", d, "ok", None)
    d = json.loads(json.dumps(a.scenario))
    d["fires"] = d["fires"][:1]
    case("one fire plans", d, "ok", None, fast=True)
    return out


def _deep(n: int, open_: str = "[", close: str = "]") -> str:
    return open_ * n + close * n


def nesting_cases(a: Assets) -> list[Case]:
    out: list[Case] = []
    for n, fast in ((100_000, True), (2_000, False), (40, False)):
        base = a.scenario_json()
        inner = base.replace('"name": "yan2024"', f'"name": {_deep(n)}')
        out.append(Case(f"scenario .json name nested {n} deep", "nesting",
                        run("mission", "--scenario", "s.json", "--out", "out", *QUICK),
                        key=r"s\.json: lists or tables nested deeper than",
                        files={"s.json": inner}, fast=fast and n == 100_000))
        toml = "name = " + _deep(n) + "\n[workspace]\nlower = [0, 0, 0]\n"
        out.append(Case(f"scenario .toml name nested {n} deep", "nesting",
                        run("mission", "--scenario", "s.toml", "--out", "out", *QUICK),
                        key=r"s\.toml: (lists or tables nested deeper than|not valid TOML)",
                        files={"s.toml": toml}, fast=fast))
        dicts = '{"a": ' * n + "1" + "}" * n
        out.append(Case(f"scenario .json tables nested {n} deep", "nesting",
                        run("mission", "--scenario", "s.json", "--out", "out", *QUICK),
                        key=r"s\.json: lists or tables nested deeper than",
                        files={"s.json": dicts}))
        for cmd in ("export", "view"):
            extra = ["--origin", ORIGIN] if cmd == "export" else []
            out.append(Case(f"{cmd}: mission.json nested {n} deep", "nesting",
                            run(cmd, "m.json", *extra),
                            key=r"m\.json: lists or tables nested deeper than",
                            files={"m.json": _deep(n)}, fast=fast and n == 100_000))
            out.append(Case(f"{cmd}: scenario nested {n} deep inside mission.json", "nesting",
                            run(cmd, "m.json", *extra),
                            key=r"m\.json: lists or tables nested deeper than",
                            files={"m.json": '{"schema": 2, "scenario": ' + _deep(n)
                                   + ', "legs": []}'}))
    # just under the limit: refused by type, not by depth
    out.append(Case("scenario name nested 20 deep (a type error)", "nesting",
                    run("mission", "--scenario", "s.json", "--out", "out", *QUICK),
                    key=r"name: must be a non-empty string",
                    files={"s.json": a.scenario_json().replace('"name": "yan2024"',
                                                               f'"name": {_deep(20)}')}))
    return out


def mission_cases(a: Assets) -> list[Case]:
    """mission.json files for export and view: the base mission mutated."""
    out: list[Case] = []
    muts: list[tuple[str, Callable[[dict[str, Any]], Any] | str, str, bool]] = [
        ("not JSON", "{not json", r"not valid JSON", True),
        ("empty", "", r"not valid JSON", False),
        ("a list", "[1, 2, 3]", r"expected an object", False),
        ("UTF-16", "\ufeff{}".encode("utf-16").decode("latin-1"), r"", False),
        ("schema 99", lambda d: d.update(schema=99), r"schema: unsupported version", True),
        ("schema '2'", lambda d: d.update(schema="2"), r"schema: unsupported version", False),
        ("schema true", lambda d: d.update(schema=True), r"schema: unsupported version", False),
        ("legs 'abc'", lambda d: d.update(legs="abc"), r"legs: expected a non-empty list", True),
        ("legs []", lambda d: d.update(legs=[]), r"legs: expected a non-empty list", False),
        ("legs [1]", lambda d: d.update(legs=[1]), r"legs\[0\]: expected an object", False),
        ("legs null", lambda d: d.update(legs=None), r"legs: expected a non-empty list", False),
        ("no scenario", lambda d: d.pop("scenario"), r"scenario: is required", False),
        ("scenario 'x'", lambda d: d.update(scenario="x"), r"scenario: ", False),
        ("samples NaN", lambda d: d["legs"][0]["pso"]["samples"][3].__setitem__(2, math.nan),
         r"legs\[0\]\.pso\.samples\[3\]: expected finite numbers", False),
        ("samples 1e308", lambda d: d["legs"][0]["pso"]["samples"][3].__setitem__(0, 1e308),
         r"legs\[0\]\.pso\.samples\[3\]: lies far outside", False),
        ("samples strings", lambda d: d["legs"][0]["pso"].update(samples=[["a", "b", "c"]] * 3),
         r"legs\[0\]\.pso\.samples\[0\]: expected \[x, y, z\]", False),
        ("samples 2-D", lambda d: d["legs"][0]["pso"].update(samples=[[0, 0]] * 5),
         r"legs\[0\]\.pso\.samples\[0\]", False),
        ("samples empty", lambda d: d["legs"][0]["pso"].update(samples=[]),
         r"legs\[0\]\.pso\.samples", False),
        ("samples missing", lambda d: d["legs"][0]["pso"].pop("samples"),
         r"legs\[0\]\.pso\.samples: is required", False),
        ("truncated leg", lambda d: d["legs"][0]["pso"].update(
            samples=d["legs"][0]["pso"]["samples"][:5]), r"legs\[0\]\.pso\.samples\[4\]", False),
        ("reversed leg", lambda d: d["legs"][1]["pso"].update(
            samples=d["legs"][1]["pso"]["samples"][::-1]), r"legs\[1\]\.pso\.samples\[0\]",
         False),
        ("target unknown", lambda d: d["legs"][0].update(target="F9"),
         r"legs\[0\]\.target: no such fire", False),
        ("from moved", lambda d: d["legs"][2].update({"from": [1, 1, 1]}),
         r"legs\[2\]\.from", False),
        ("legs out of order", lambda d: d.update(legs=d["legs"][::-1]), r"legs\[0\]", False),
        ("times decrease", lambda d: d["legs"][0]["trajectory"]["t"].__setitem__(
            3, -5.0), r"legs\[0\]\.trajectory\.t\[3\]: times must not decrease", False),
        ("trajectory 'x'", lambda d: d["legs"][0].update(trajectory="x"),
         r"legs\[0\]\.trajectory: expected an object", False),
        ("dispatch uav twice", lambda d: d["dispatch"][1].update(uav=d["dispatch"][0]["uav"]),
         r"dispatch\[1\]\.uav: appears twice", False),
        ("dispatch 'x'", lambda d: d.update(dispatch="x"), r"dispatch: expected a list", False),
        ("dispatch fire unknown", lambda d: d["dispatch"][0].update(fire="F9"),
         r"dispatch\[0\]\.fire: no such fire", False),
        ("dispatch end moved", lambda d: d["dispatch"][0].update(station=[1, 1, 1]),
         r"dispatch\[0\]\.trajectory\.position\[-1\]", False),
        ("scenario bad hill", lambda d: d["scenario"]["terrain"]["hills"][0].update(
            spread=[-1, 1]), r"scenario: terrain\.hills\[0\]\.spread\[0\]", False),
        ("scenario unknown key", lambda d: d["scenario"].update(colour="red"),
         r"scenario: colour: unknown key", False),
        ("scenario vehicle bad", lambda d: d["scenario"]["vehicle"].update(max_speed=1e9,
                                                                           cruise_speed=1e9),
         r"scenario: vehicle\.max_speed: must lie in", False),
        ("order wrong", lambda d: d.update(order=["F2", "F1"]), r"order: does not match", False),
        ("geo 'x'", lambda d: d.update(geo="x"), r"geo: expected an object", False),
        ("geo.origin 5", lambda d: d.update(geo={"origin": 5}), r"geo\.origin: must be a list",
         False),
        ("geo.origin lat 91", lambda d: d.update(geo={"origin": [91, 0, 0]}),
         r"geo\.origin\[0\]: latitude must be in", False),
    ]
    def mutated(mut: Callable[[dict[str, Any]], Any]) -> Callable[[], str]:
        def make() -> str:  # planned lazily: --list plans nothing
            d = a.mission_dict()
            mut(d)
            return json.dumps(d)
        return make

    for name, mut, key, fast in muts:
        text = mut if isinstance(mut, str) else mutated(mut)
        for cmd in ("export", "view"):
            extra = ["--origin", ORIGIN] if cmd == "export" else []
            k = r"m\.json: " + key if key else r"m\.json: "
            out.append(Case(f"{cmd}: mission {name}", "mission", run(cmd, "m.json", *extra),
                            key=k, files={"m.json": text}, fast=fast and cmd == "view"))
    # view and export of the base mission: valid
    for cmd, extra, outfile in (("export", ["--origin", ORIGIN, "--out", "r.plan", "--format",
                                            "plan"], "r.plan"),
                                ("view", ["--out", "v.html"], "v.html")):
        out.append(Case(f"{cmd}: the base mission", "mission", run(cmd, "m.json", *extra),
                        "ok", files={"m.json": lambda: a.mission}, outputs=(outfile,),
                        fast=True))
    # the same mission, huge or endless
    out.append(Case("view: mission.json is /dev/zero", "huge", run("view", "/dev/zero"),
                    key=r"zero: larger than the 512 MiB"))
    out.append(Case("export: a 600 MB mission.json", "huge",
                    run("export", "m.json", "--origin", ORIGIN),
                    key=r"m\.json: larger than the 512 MiB",
                    setup=lambda d: os.truncate(_touch(d / "m.json"), 600 * 2 ** 20)))
    return out


def _touch(p: Path) -> Path:
    p.write_bytes(b"")
    return p


def geotiff_cases(a: Assets) -> list[Case]:
    out: list[Case] = []

    def case(name: str, files: dict[str, Any], key: str | None, expect: str = "error",
             scenario: str | None = None, fast: bool = False, setup: Any = None,
             timeout: float | None = None, args: tuple[str, ...] = tuple(QUICK)) -> None:
        f = {"s.toml": scenario if scenario is not None else dem_scenario(), **files}
        out.append(Case(f"geotiff {name}", "geotiff",
                        run("mission", "--scenario", "s.toml", "--out", "out", *args), expect,
                        key, files=f, fast=fast, setup=setup, timeout=timeout,
                        outputs=("out/mission.json",) if expect == "ok" else ()))

    dem = lambda: a.dem  # noqa: E731
    case("valid", {"dem.tif": dem}, None, "ok", fast=True)
    for frac, fast in ((0.5, True), (0.1, False), (0.02, False)):
        case(f"truncated to {frac:.0%}", {"dem.tif": lambda f=frac: a.dem[:int(len(a.dem) * f)]},
             r"terrain\.file: cannot read .*dem\.tif", fast=fast)
    case("empty file", {"dem.tif": b""}, r"terrain\.file: cannot read")
    case("a text file", {"dem.tif": b"not a tiff\n" * 100}, r"terrain\.file: cannot read")
    case("a folder", {}, r"terrain\.file", setup=lambda d: (d / "dem.tif").mkdir())
    case("missing", {}, r"terrain\.file: no such file")
    case("corrupt bytes", {"dem.tif": lambda: _corrupt(a.dem)}, r"terrain\.file: cannot read")
    case("band 2 of 1", {"dem.tif": dem}, r"terrain\.band",
         scenario=dem_scenario(terrain="band = 2\n"))
    case("band 0", {"dem.tif": dem}, r"terrain\.band", scenario=dem_scenario(terrain="band = 0\n"))
    case("cell 0.01", {"dem.tif": dem}, r"terrain\.cell: 0\.01 m makes a grid of",
         scenario=dem_scenario(terrain="cell = 0.01\n"), fast=True)
    case("cell nan", {"dem.tif": dem}, r"terrain\.cell",
         scenario=dem_scenario(terrain="cell = nan\n"))
    case("cell -5", {"dem.tif": dem}, r"terrain\.cell",
         scenario=dem_scenario(terrain="cell = -5.0\n"))
    case("cell 1e9", {"dem.tif": dem}, r"terrain", "either",
         scenario=dem_scenario(terrain="cell = 1e9\n"))
    case("sha256 mismatch", {"dem.tif": dem}, r"terrain\.sha256",
         scenario=dem_scenario(terrain='sha256 = "00ff"\n'))
    case("nodata 'maybe'", {"dem.tif": dem}, r"terrain\.nodata",
         scenario=dem_scenario(terrain='nodata = "maybe"\n'))
    case("fire off the DEM", {"dem.tif": dem}, r"fires\[0\]\.latlon: lies off the DEM",
         scenario=dem_scenario(b=(20000.0, 20000.0)))
    case("scale 2 on a DEM", {"dem.tif": dem}, r"scale",
         scenario=dem_scenario().replace('units = "m"\n', "scale = 2.0\n"))
    case("workspace beyond the DEM", {"dem.tif": dem}, r"workspace: extends beyond the DEM",
         scenario=dem_scenario(extra="").replace(
             "[planner]", "[workspace]\nlower = [-50000, -50000, 0]\nupper = [50000, 50000, "
             "5000]\n[planner]"))
    case("no CRS", {}, r"terrain\.file: dem\.tif has no CRS", scenario=dem_scenario(units=""),
         setup=lambda d: make_dem(d / "dem.tif", crs=None))
    for name, kw, key in (
            ("rotated", dict(transform=__import__("affine").Affine(50, 10, E0, 10, -50, N0)),
             r"terrain\.file: dem\.tif is a rotated raster"),
            ("all nodata", dict(nodata=-9999.0, fill=-9999.0), r"no valid height"),
            ("int16", dict(dtype="int16"), None)):
        def make(d: Path, kw: dict[str, Any] = kw) -> None:
            kw = dict(kw)
            fill = kw.pop("fill", None)
            make_dem(d / "dem.tif", **kw)
            if fill is not None:
                import rasterio

                with rasterio.open(d / "dem.tif", "r+") as ds:
                    ds.write(ds.read(1) * 0 + fill, 1)
        case(name, {}, key, "ok" if key is None else "error", setup=make)
    # huge, sparse and tiled: read by window, at a bounded resolution
    case("100000^2 sparse tiled, fires inside", {}, None, "ok", setup=_sparse,
         scenario=dem_scenario(file="big.tif", a=(48500.0, 48500.0), b=(50000.0, 50500.0)),
         timeout=400)
    case("100000^2 sparse tiled, cut short", {}, r"terrain\.file: cannot read the heights",
         setup=lambda d: _sparse(d, cut=0.6),
         scenario=dem_scenario(file="big.tif", a=(49500.0, 49500.0), b=(50500.0, 50500.0)))
    return out


def _corrupt(b: bytes) -> bytes:
    x = bytearray(b)
    for i in range(len(x) // 3, len(x), 997):
        x[i] ^= 0xFF
    return bytes(x[:len(x) // 2])


def _sparse(d: Path, cut: float | None = None) -> None:
    """A 100000 x 100000 GeoTIFF of 1 m cells, tiled and sparse: heights only in a 3000^2
    block around (50 km, 50 km) of the raster's south-west corner."""
    import numpy as np
    import rasterio
    from rasterio.transform import from_origin
    from rasterio.windows import Window

    n = 100_000
    p = d / "big.tif"
    with rasterio.open(p, "w", driver="GTiff", height=n, width=n, count=1, dtype="float32",
                       crs=CRS, transform=from_origin(E0, N0 + n, 1.0, 1.0), tiled=True,
                       blockxsize=256, blockysize=256, sparse_ok=True, nodata=-9999) as dst:
        yy, xx = np.mgrid[0:3000, 0:3000]
        z = 300 + 100 * np.exp(-((xx - 1500) ** 2 + (yy - 1500) ** 2) / 700 ** 2)
        dst.write(z.astype("float32"), 1, window=Window(48500, 48500, 3000, 3000))
    if cut is not None:
        data = p.read_bytes()
        p.write_bytes(data[:int(len(data) * cut)])


def huge_cases(a: Assets) -> list[Case]:
    out: list[Case] = []

    def case(name: str, d: dict[str, Any], key: str | None, expect: str = "error",
             fast: bool = False, args: tuple[str, ...] = ("--refine", "none", "--no-figures"),
             timeout: float | None = None) -> None:
        out.append(Case(f"huge {name}", "huge",
                        run("mission", "--scenario", "s.json", "--out", "out", *args), expect,
                        key, files={"s.json": json.dumps(d)}, fast=fast, timeout=timeout,
                        outputs=("out/mission.json",) if expect == "ok" else ()))

    case("fleet.separation = 1e-9", a.mutated("fleet.separation", 1e-9),
         r"fleet\.separation: 1e-09 .* instants", fast=True)
    d = a.mutated("vehicle.max_speed", 1e-9)
    d["vehicle"]["cruise_speed"] = 1e-9
    case("speeds 1e-9", d, r"vehicle\.max_speed: must lie in", fast=True)
    d = a.mutated("vehicle.max_speed", 1e9)
    d["vehicle"]["cruise_speed"] = 1e9
    case("speeds 1e9", d, r"vehicle\.max_speed: must lie in", fast=True)
    case("max_accel = 1e-6", a.mutated("vehicle.max_accel", 1e-6),
         r"vehicle\.max_accel: must lie in", fast=True)
    case("max_accel = 0.05 (the floor)", a.mutated("vehicle.max_accel", 0.05), None, "either",
         timeout=300)
    d = a.mutated("vehicle.cruise_speed", 0.05)
    case("cruise 0.05 m/s over a 100 km workspace", _scale(d, 1000.0),
         r"vehicle\.cruise_speed: .* more than the 1,000,000 time steps")
    case("fleet.size = 1000000", a.mutated("fleet.size", 1_000_000),
         r"fleet\.size: at most 1,000 UAVs", fast=True)
    case("fleet.size = 1000", a.mutated("fleet.size", 1000),
         r"(fleet\.size: 1,000 UAVs need pads|fleet: room for only)", "either", timeout=300)
    fires = [{"name": f"F{i}", "position": [5 + (i % 30) * 3, 5 + (i // 30) * 2.5, 0.0],
              "area": 100.0, "severity": 1.0} for i in range(1000)]
    flat = {"name": "flat", "workspace": {"lower": [0, 0, 0], "upper": [100, 100, 100]},
            "terrain": {"hills": []}, "start": {"position": [0, 0, 0]}, "fires": fires}
    case("1000 fires with area on flat ground", flat, r"fires: at most 100 fires", fast=True)
    case("particles x iterations", a.mutated("planner.particles", 10_000) | {
        "planner": {"particles": 10_000, "iterations": 100_000}},
        r"planner\.iterations: planner\.particles x planner\.iterations")
    case("order shortest with 60 fires", dict(flat, fires=fires[:60]),
         r"fires: --order shortest plans every pair", args=("--order", "shortest", *QUICK))
    # big scenario files
    out.append(Case("huge --scenario /dev/zero", "huge",
                    run("mission", "--scenario", "/dev/zero", "--out", "out", *QUICK),
                    key=r"zero: larger than the 64 MiB", fast=True))
    out.append(Case("huge a 100 MB scenario file", "huge",
                    run("mission", "--scenario", "s.toml", "--out", "out", *QUICK),
                    key=r"s\.toml: larger than the 64 MiB",
                    setup=lambda d: os.truncate(_touch(d / "s.toml"), 100 * 2 ** 20)))
    hm = {"name": "hm", "workspace": {"lower": [0, 0, 0], "upper": [4999, 4999, 100]},
          "terrain": {"kind": "heightmap", "x": list(range(5000)), "y": list(range(5000)),
                      "heights": "PLACEHOLDER"}, "start": {"position": [1, 1, 0]},
          "fires": [{"position": [100, 100, 0], "area": 100.0}]}
    out.append(Case("huge inline heightmap 5000^2", "huge",
                    run("mission", "--scenario", "s.json", "--out", "out", *QUICK),
                    key=r"s\.json: (larger than the 64 MiB|terrain\.heights: at most)",
                    setup=lambda d: _heightmap(d / "s.json", hm, 5000)))
    return out


def _scale(d: dict[str, Any], k: float) -> dict[str, Any]:
    """The scenario ``d`` with every length multiplied by ``k``."""
    d = json.loads(json.dumps(d))
    d["workspace"] = {key: [v * k for v in vals] for key, vals in d["workspace"].items()}
    for h in d["terrain"]["hills"]:
        h["center"] = [v * k for v in h["center"]]
        h["height"] *= k
        h["spread"] = [v * k for v in h["spread"]]
    d["start"]["position"] = [v * k for v in d["start"]["position"]]
    for f in d["fires"]:
        f["position"] = [v * k for v in f["position"]]
    d["fleet"]["base"] = [[v * k for v in b] for b in d["fleet"]["base"]]
    d["fleet"]["separation"] *= k
    return d


def _heightmap(p: Path, d: dict[str, Any], n: int) -> None:
    row = "[" + ", ".join(["0"] * n) + "]"
    text = json.dumps(d).replace('"PLACEHOLDER"', "[" + ", ".join([row] * n) + "]")
    p.write_text(text)


def cli_cases(a: Assets) -> list[Case]:
    out: list[Case] = []
    base = {"s.json": a.scenario_json()}

    def mission(name: str, args: list[str], key: str | None, expect: str = "error",
                fast: bool = False, timeout: float | None = None) -> None:
        out.append(Case(f"mission {name}", "cli", run("mission", "--out", "out", *args), expect,
                        key, fast=fast, timeout=timeout,
                        outputs=("out/mission.json",) if expect == "ok" else ()))

    for v, fast in (("100000", True), ("inf", True), ("nan", False), ("0", False),
                    ("-1", False), ("1e-9", False), ("1e308", False), ("abc", False)):
        key = r"--dpi: need a number" if v != "abc" else r"argument --dpi: invalid float"
        mission(f"--dpi {v}", ["--refine", "none", "--no-dispatch", "--dpi", v], key, fast=fast)
    mission("--format jpg", ["--format", "jpg"], r"argument --format: invalid choice")
    mission("--dpi 1200 --no-figures (not drawn)", [*QUICK, "--dpi", "1200"], None, "ok")
    mission("--jobs 1000", [*QUICK, "--jobs", "1000"], None, "ok", fast=True)
    for v in ("0", "-2", "abc"):
        mission(f"--jobs {v}", [*QUICK, "--jobs", v], r"--jobs")
    for v in ("-1", "abc", "1e3"):
        mission(f"--seed {v}", [*QUICK, "--seed", v], r"--seed")
    mission("--seed 10**30", [*QUICK, "--seed", str(10 ** 30)], None, "either")
    for v in ("0", "-1", "1000000", "abc"):
        mission(f"--uavs {v}", ["--refine", "none", "--no-figures", "--uavs", v], r"--uavs")
    mission("--min-per-fire 5", [*QUICK, "--min-per-fire", "5"], r"--min-per-fire: 5 fires x 5")
    mission("--min-per-fire -1", [*QUICK, "--min-per-fire", "-1"], r"--min-per-fire")
    mission("--preset magic", [*QUICK, "--preset", "magic"], r"--preset: unknown preset")
    mission("--refine magic", ["--refine", "magic"], r"argument --refine: invalid choice")
    mission("--order magic", ["--order", "magic"], r"argument --order: invalid choice")
    for addr, fast in (("bogus", True), ("tcp://127.0.0.1:1", True), ("http://x:1", False),
                       ("tcp://127.0.0.1:99999", False), ("tcp://nonexistent.invalid:8786",
                                                         False)):
        mission(f"--dask {addr}", ["--refine", "none", "--no-figures", "--dask", addr],
                r"--dask: ", fast=fast)
    mission("--dask with --no-dispatch", [*QUICK, "--dask", "tcp://127.0.0.1:1"],
            r"--dask: with --no-dispatch and --order given", fast=True)
    # --dask at a web server, and at a socket that never speaks (set up in the harness)
    for which in ("web", "silent"):
        out.append(Case(f"mission --dask at a {which} server", "cli",
                        run("mission", "--out", "out", "--refine", "none", "--no-figures",
                            "--dask", f"@{which}"), key=r"--dask: .*did not answer as a dask "
                        r"scheduler within 5 s", fast=which == "web"))
    # --scenario
    for spec, key in (("nope.toml", r"scenario: no file 'nope\.toml'"), ("", r"scenario: empty"),
                      (".", r"is a folder"), ("/dev/null", r"null: .*is required"),
                      ("yan2024x", r"no built-in of that name")):
        mission(f"--scenario {spec!r}", ["--scenario", spec, *QUICK], key)
    # --out
    out.append(Case("mission --out is a file", "cli", run("mission", "--out", "f", *QUICK),
                    key=r"--out: 'f' is a file, not a folder", files={"f": "x"}))
    out.append(Case("mission --out under a file", "cli",
                    run("mission", "--out", "f/sub", *QUICK), key=r"--out: cannot write in",
                    files={"f": "x"}))
    out.append(Case("mission --out ''", "cli", run("mission", "--out", " ", *QUICK),
                    key=r"--out: empty folder name"))
    out.append(Case("mission --out /proc/fireswarm", "cli",
                    run("mission", "--out", "/proc/fireswarm", *QUICK), key=r"--out: cannot"))
    out.append(Case("mission --out new nested folders", "cli",
                    run("mission", "--out", "a/b/c", *QUICK), "ok",
                    outputs=("a/b/c/mission.json",)))
    # export options
    def export(name: str, args: list[str], key: str | None, expect: str = "error",
               fast: bool = False, setup: Any = None, outputs: tuple[str, ...] = ()) -> None:
        out.append(Case(f"export {name}", "cli", run("export", "m.json", *args), expect, key,
                        files={"m.json": lambda: a.mission}, fast=fast, setup=setup,
                        outputs=outputs))

    for opt, vals in (("--tolerance", ("0", "nan", "inf", "-1", "abc")),
                      ("--loiter", ("-1", "inf", "nan")),
                      ("--accept-radius", ("-1", "nan", "inf"))):
        for v in vals:
            key = opt.lstrip("-").replace("-", "_")
            export(f"{opt} {v}", ["--origin", ORIGIN, opt, v],
                   rf"({key}|argument {opt}): ")
    export("--tolerance 1e308 (repaired, clear)", ["--origin", ORIGIN, "--tolerance", "1e308",
                                                   "--out", "r.wpl"], None, "ok",
           outputs=("r.wpl",))
    for v in ("91,0,0", "0,181,0", "a,b,c", "1,2", "nan,0,0", "1,2,3,4"):
        export(f"--origin {v}", ["--origin", v], r"(--origin|origin)")
    export("no origin", [], r"origin: scenario 'yan2024' has no \[geo\] origin")
    export("--format kml", ["--origin", ORIGIN, "--format", "kml"], r"argument --format")
    export("--end fly", ["--origin", ORIGIN, "--end", "fly"], r"argument --end")
    export("--out the input", ["--origin", ORIGIN, "--out", "m.json"],
           r"--out: 'm\.json' is the input mission", fast=True)
    export("--out an existing folder", ["--origin", ORIGIN, "--out", "exp"],
           r"--out: 'exp' is a folder; give the file to write", fast=True,
           setup=lambda d: (d / "exp").mkdir())
    export("--out in a missing folder", ["--origin", ORIGIN, "--out", "nope/r.plan"],
           r"--out: no folder 'nope' to write 'r\.plan' in", fast=True)
    export("--all-uavs onto a file", ["--origin", ORIGIN, "--all-uavs", "m.json"],
           r"--all-uavs: 'm\.json' exists and is not a folder")
    export("--all-uavs into a new folder", ["--origin", ORIGIN, "--format", "plan",
                                            "--all-uavs", "fleet"], None, "ok",
           outputs=("fleet/fleet.json",))
    export("a planted symlink at the old temporary name",
           ["--origin", ORIGIN, "--out", "exp/r.plan", "--format", "plan"], None, "ok",
           setup=_plant("exp/r.plan.tmp"), outputs=("exp/r.plan",))
    # view options
    def view(name: str, args: list[str], key: str | None, expect: str = "error",
             fast: bool = False, setup: Any = None, outputs: tuple[str, ...] = ()) -> None:
        out.append(Case(f"view {name}", "cli", run("view", "m.json", *args), expect, key,
                        files={"m.json": lambda: a.mission}, fast=fast, setup=setup,
                        outputs=outputs))

    for v, fast in (("inf", True), ("nan", False), ("0", False), ("-1", False),
                    ("1e308", False)):
        view(f"--exaggeration {v}", ["--exaggeration", v], r"--exaggeration: need a number",
             fast=fast)
    view("--exaggeration 1e-3", ["--exaggeration", "1e-3", "--out", "v.html"], None, "ok",
         outputs=("v.html",))
    view("--out the input", ["--out", "m.json"], r"--out: 'm\.json' is the input mission",
         fast=True)
    view("--out a hard link to the input", ["--out", "h.json"], r"--out: .*is the input",
         setup=lambda d: os.link(d / "m.json", d / "h.json"))
    view("--out an existing folder", ["--out", "exp"], r"--out: 'exp' is a folder",
         setup=lambda d: (d / "exp").mkdir())
    view("--out in a missing folder", ["--out", "nope/v.html"], r"--out: no folder 'nope'")
    view("a planted symlink at the old temporary name", ["--out", "exp/v.html"], None, "ok",
         setup=_plant("exp/v.html.tmp"), outputs=("exp/v.html",), fast=True)
    view("--tiles javascript:", ["--out", "v.html", "--tiles", "javascript:alert(1)"], None,
         "ok", outputs=("v.html",))
    out.append(Case("view of a missing file", "cli", run("view", "nope.json"),
                    key=r"mission: no such file"))
    # scenario and assess
    out.append(Case("scenario export --out the input", "cli",
                    run("scenario", "export", "s.json", "--out", "s.json"),
                    key=r"--out: 's\.json' is the input scenario", files=base))
    out.append(Case("scenario export --out a folder", "cli",
                    run("scenario", "export", "yan2024", "--out", "d"), key=r"--out: 'd' is a "
                    "folder", setup=lambda d: (d / "d").mkdir()))
    out.append(Case("scenario show bad", "cli", run("scenario", "show", "s.json"),
                    key=r"s\.json: fleet\.size", files={"s.json": json.dumps(
                        a.mutated("fleet.size", -3))}))
    out.append(Case("assess --uavs 0", "cli", run("assess", "--uavs", "0"), key=r"--uavs"))
    out.append(Case("--version", "cli", run("--version"), "ok", fast=True))
    return out


def _plant(rel: str) -> Callable[[Path], None]:
    """A symlink at ``rel`` to a precious file the run must not touch."""
    def setup(d: Path) -> None:
        (d / "precious.txt").write_text("keep me")
        (d / rel).parent.mkdir(parents=True, exist_ok=True)
        (d / rel).symlink_to(d / "precious.txt")
    return setup


def signal_cases(a: Assets) -> list[Case]:
    prev = ["mission", "--out", "out", *QUICK]
    return [
        Case("Ctrl-C during the refinement keeps the previous output", "signal",
             [Step(["-v", "mission", "--out", "out", "--no-figures", "--no-dispatch"],
                   signal=signal.SIGINT, at=r"leg 1/5")], "interrupted", prepare=prev,
             fast=True),
        Case("Ctrl-C during the dispatch keeps the previous output", "signal",
             [Step(["-v", "mission", "--out", "out", "--refine", "none", "--no-figures",
                    "--uavs", "4"], signal=signal.SIGINT, at=r"dispatching")], "interrupted",
             prepare=prev),
        Case("SIGKILL mid-run, then a run cleans up after it", "signal",
             [Step(["-v", "mission", "--out", "out", "--no-figures", "--no-dispatch"],
                   signal=signal.SIGKILL, at=r"leg 2/5"), Step(prev)], "ok",
             outputs=("out/mission.json",), fast=True),
        Case("SIGTERM mid-run, then a run cleans up after it", "signal",
             [Step(["-v", "mission", "--out", "out", "--no-figures", "--no-dispatch"],
                   signal=signal.SIGTERM, at=r"leg 2/5"), Step(prev)], "ok",
             outputs=("out/mission.json",)),
        Case("two runs into one folder at once", "signal",
             [Step(prev + ["--seed", "1"]), Step(prev + ["--seed", "2"])], "ok",
             outputs=("out/mission.json",), concurrent=True),
        Case("a run after a view leaves no stale view", "signal",
             [Step(["mission", "--out", "out", "--refine", "none", "--no-dispatch",
                    "--no-figures", "--seed", "5"])], "ok", outputs=("out/mission.json",),
             prepare=["mission", "--out", "out", "--refine", "none", "--no-dispatch",
                      "--view"], absent=("out/mission.html", "out/fig08_paths_3d.png")),
    ]


def disk_cases(a: Assets) -> list[Case]:
    """A 2 MB tmpfs mounted at ``full/`` (skipped where it cannot be mounted)."""
    return [
        Case("disk full: view", "disk", run("view", "m.json", "--out", "full/v.html"),
             key=r"--out: cannot write 'full/v\.html': no space left on the device",
             files={"m.json": lambda: a.mission}, needs="tmpfs", fast=True),
        Case("disk full: mission --view", "disk",
             run("mission", "--out", "full/out", "--refine", "none", "--no-dispatch", "--view"),
             key=r"--out: cannot write 'full/out/[^/.]+\.\w+': no space left on the device",
             needs="tmpfs"),
        Case("disk full: export csv", "disk",
             run("export", "m.json", "--origin", ORIGIN, "--format", "csv", "--out",
                 "full/r.csv"), key=r"--out: cannot write 'full/r\.csv': no space left",
             files={"m.json": lambda: a.mission}, needs="tmpfs", setup=_fill("full"),),
        Case("disk full: scenario export", "disk",
             run("scenario", "export", "yan2024", "--out", "full/s.toml"),
             key=r"--out: cannot write 'full/s\.toml': no space left", needs="tmpfs",
             setup=_fill("full")),
    ]


def _fill(rel: str) -> Callable[[Path], None]:
    """Fill the (mounted) folder ``rel`` to the last byte with a file of its own."""
    def setup(d: Path) -> None:
        fd = os.open(d / rel / "filler", os.O_WRONLY | os.O_CREAT, 0o644)
        try:
            while os.write(fd, b"\0" * 4096):
                pass
        except OSError:  # full
            pass
        finally:
            os.close(fd)
    return setup


GENERATORS = {"scenario": scenario_cases, "nesting": nesting_cases, "mission": mission_cases,
              "geotiff": geotiff_cases, "huge": huge_cases, "cli": cli_cases,
              "signal": signal_cases, "disk": disk_cases}


# --------------------------------------------------------------------------------------------
# running and judging


def snapshot(folder: Path) -> dict[str, str]:
    """Every entry under ``folder`` (hidden ones too): file digests, folders, link targets."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(folder):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            rel = str(p.relative_to(folder))
            if p.is_symlink():
                out[rel] = "-> " + os.readlink(p)
            elif p.is_dir():
                out[rel] = "<dir>"
            else:
                st = p.stat()
                if st.st_size > 8 * 2 ** 20:
                    out[rel] = f"{st.st_size}:{st.st_mtime_ns}"
                else:
                    out[rel] = hashlib.sha1(p.read_bytes()).hexdigest()
    return out


@dataclass
class Result:
    case: Case
    verdict: str  # kept, broken, skipped
    why: str
    rc: int | None
    stderr: str
    seconds: float


class Runner:
    def __init__(self, args: argparse.Namespace, work: Path, env: dict[str, str]) -> None:
        self.args, self.work, self.env = args, work, env
        self.servers: dict[str, str] = {}

    def start_servers(self) -> None:
        web = http.server.ThreadingHTTPServer(("127.0.0.1", 0),
                                              http.server.BaseHTTPRequestHandler)
        threading.Thread(target=web.serve_forever, daemon=True).start()
        silent = socket.socket()
        silent.bind(("127.0.0.1", 0))
        silent.listen(64)
        self._keep = (web, silent)
        self.servers = {"@web": f"tcp://127.0.0.1:{web.server_address[1]}",
                        "@silent": f"tcp://127.0.0.1:{silent.getsockname()[1]}"}

    def popen(self, argv: list[str], cwd: Path) -> subprocess.Popen:
        mem = int(self.args.mem_gb * 2 ** 30)

        def cap() -> None:
            resource.setrlimit(resource.RLIMIT_AS, (mem, mem))
            signal.signal(signal.SIGINT, signal.SIG_DFL)  # as from a terminal

        argv = [self.servers.get(x, x) for x in argv]
        return subprocess.Popen([sys.executable, "-m", "swarm.cli", *argv], cwd=cwd,
                                env=self.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, errors="replace", preexec_fn=cap,
                                start_new_session=True)

    def run_step(self, step: Step, cwd: Path, timeout: float) -> tuple[int | None, str, bool]:
        p = self.popen(step.argv, cwd)
        err: list[str] = []
        t0 = time.monotonic()
        timed_out = False
        if step.signal is not None:  # read stderr until the line, then signal
            assert p.stderr is not None
            for line in p.stderr:
                err.append(line)
                if step.at and re.search(step.at, line):
                    time.sleep(0.3)
                    os.kill(p.pid, step.signal)
                    break
                if time.monotonic() - t0 > timeout:
                    break
        try:
            out, rest = p.communicate(timeout=max(1.0, timeout - (time.monotonic() - t0)))
            err.append(rest)
        except subprocess.TimeoutExpired:
            timed_out = True
            with_group(p.pid, signal.SIGKILL)
            out, rest = p.communicate()
            err.append(rest)
        with_group(p.pid, signal.SIGKILL)  # workers it left behind, if any
        return p.returncode, "".join(err), timed_out

    def one(self, i: int, case: Case) -> Result:
        d = self.work / f"case{i:04d}"
        d.mkdir(parents=True)
        t0 = time.monotonic()
        mounted = False
        try:
            if case.needs == "tmpfs":
                mounted = mount_tmpfs(d / "full")
                if not mounted:
                    return Result(case, "skipped", "cannot mount a tmpfs here", None, "", 0.0)
            for name, data in case.files.items():
                data = data() if callable(data) else data
                (d / name).parent.mkdir(parents=True, exist_ok=True)
                if isinstance(data, bytes):
                    (d / name).write_bytes(data)
                else:
                    (d / name).write_text(data, encoding="utf-8", errors="surrogateescape")
            if case.setup is not None:
                case.setup(d)
            timeout = case.timeout or self.args.timeout
            if case.prepare:
                rc, err, to = self.run_step(Step(case.prepare), d, timeout)
                if rc != 0:
                    return Result(case, "broken", f"the preparing run failed ({rc}): "
                                  f"{_last(err)}", rc, err, time.monotonic() - t0)
            before = snapshot(d)
            if case.concurrent:
                procs = [self.popen(s.argv, d) for s in case.steps]
                res = []
                for p in procs:
                    try:
                        _, e = p.communicate(timeout=timeout)
                        res.append((p.returncode, e, False))
                    except subprocess.TimeoutExpired:
                        with_group(p.pid, signal.SIGKILL)
                        res.append((None, p.communicate()[1], True))
                bad = [r for r in res if r[0] != 0 or r[2]]
                rc, err, to = bad[0] if bad else res[-1]
            else:
                for step in case.steps:
                    rc, err, to = self.run_step(step, d, timeout)
                    if to:
                        break
            verdict, why = judge(case, rc, err, to, before, snapshot(d), d)
            return Result(case, verdict, why, rc, err, time.monotonic() - t0)
        except Exception as e:  # noqa: BLE001 - a harness failure is reported, not raised
            return Result(case, "broken", f"harness: {type(e).__name__}: {e}", None, "",
                          time.monotonic() - t0)
        finally:
            if mounted:
                subprocess.run(["umount", str(d / "full")], capture_output=True)
            if not self.args.keep:
                shutil.rmtree(d, ignore_errors=True)


def with_group(pid: int, sig: int) -> None:
    try:
        os.killpg(pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def mount_tmpfs(where: Path) -> bool:
    where.mkdir(exist_ok=True)
    if os.geteuid() != 0:
        return False
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(where)],
                       capture_output=True)
    return r.returncode == 0


def _last(err: str) -> str:
    lines = [x for x in err.splitlines() if x.strip()]
    return lines[-1][:300] if lines else "(nothing on stderr)"


TEMPS = re.compile(r"(^|/)\.fireswarm-|\.tmp$")
LOGGED = re.compile(r"^fireswarm: (warning: |(swarm|trajopt)\.[\w.]+: )")


def judge(case: Case, rc: int | None, err: str, timed_out: bool, before: dict[str, str],
          after: dict[str, str], d: Path) -> tuple[str, str]:
    if timed_out:
        return "broken", "timeout: " + _last(err)
    if "Traceback" in err:
        return "broken", "traceback: " + _last(err)
    if rc is not None and rc < 0:
        return "broken", f"killed by signal {-rc} (the memory cap?): {_last(err)}"
    if re.search(r"MemoryError|bad_alloc|Cannot allocate memory", err):
        return "broken", "out of memory: " + _last(err)
    expect = case.expect
    if expect == "either":
        expect = "error" if rc == 2 else "ok"
    lines = [x for x in err.splitlines() if x.strip()]
    if expect == "error":
        if rc != 2:
            return "broken", f"exit {rc}, expected 2: {_last(err)}"
        # the error is one line, the last; before it only argparse's usage or what the run
        # logged while it worked (a late error: "fireswarm: swarm.strategy.mission: ...")
        errors = [x for x in lines if x.startswith("fireswarm: error: ")]
        other = [x for x in lines if not x.startswith("fireswarm: error: ")
                 and not x.startswith("usage: ") and not x.startswith(" ")
                 and not LOGGED.match(x)]
        if len(errors) != 1 or other or lines[-1] != errors[0]:
            return "broken", f"not one line: {lines[:4]}"
        if case.key and not re.search(case.key, errors[0]):
            return "broken", f"does not name /{case.key}/: {errors[0][:300]}"
        if after != before:
            changed = sorted(set(after) ^ set(before) | {k for k in after if k in before
                                                          and after[k] != before[k]})
            return "broken", f"refused, but the folder changed: {changed[:6]}"
        return "kept", errors[0][:200]
    if expect == "interrupted":
        if rc != 130:
            return "broken", f"exit {rc}, expected 130: {_last(err)}"
        if after != before:
            return "broken", "interrupted, but the folder changed"
        return "kept", "exit 130, previous output intact"
    # ok
    if rc not in case.codes:
        return "broken", f"exit {rc}, expected {case.codes}: {_last(err)}"
    temps = [k for k in after if TEMPS.search(k) and k not in before]
    if temps:
        return "broken", f"left temporaries: {temps[:4]}"
    for rel in case.outputs:
        p = d / rel
        if not p.is_file() or p.stat().st_size == 0:
            return "broken", f"no output {rel}"
        if rel.endswith(".json"):
            try:
                json.loads(p.read_text())
            except ValueError:
                return "broken", f"{rel} is not whole JSON"
    for rel, digest in before.items():  # inputs unchanged (outputs may be replaced)
        if rel in case.outputs or rel.startswith("out"):
            continue
        if after.get(rel) != digest:
            return "broken", f"input {rel} changed or lost"
    if "precious.txt" in before and (d / "precious.txt").read_text() != "keep me":
        return "broken", "wrote through a planted symlink"
    stale = [rel for rel in case.absent if (d / rel).exists()]
    if stale:
        return "broken", f"stale outputs of an earlier run left beside the new: {stale}"
    return "kept", f"exit {rc}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fast", action="store_true", help="the CI subset")
    ap.add_argument("--only", default=None, help="comma-separated kinds: " +
                    ", ".join(GENERATORS))
    ap.add_argument("--match", default=None, help="only cases whose name matches this regex")
    ap.add_argument("--jobs", type=int, default=2, help="cases run at once (default 2)")
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds per run (120)")
    ap.add_argument("--mem-gb", type=float, default=3.0, help="address-space cap (3 GiB)")
    ap.add_argument("--list", action="store_true", help="list the cases, run nothing")
    ap.add_argument("--keep", action="store_true", help="keep the case folders")
    ap.add_argument("--json", default=None, help="write every result to this file")
    ap.add_argument("-v", "--verbose", action="store_true", help="a line per case")
    args = ap.parse_args(argv)

    work = Path(tempfile.mkdtemp(prefix="fireswarm-fuzz-"))
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1", MPLBACKEND="Agg",
               PYTHONWARNINGS="ignore")
    assets = Assets(work, env)
    kinds = list(GENERATORS) if args.only is None else args.only.split(",")
    cases = [c for k in kinds for c in GENERATORS[k](assets)]
    if args.fast:
        cases = [c for c in cases if c.fast]
    if args.match:
        cases = [c for c in cases if re.search(args.match, c.name)]
    if args.list:
        for c in cases:
            print(f"{c.kind:9s} {'fast ' if c.fast else '     '}{c.expect:11s} {c.name}")
        print(f"{len(cases)} cases")
        return 0
    runner = Runner(args, work, env)
    runner.start_servers()
    t0 = time.monotonic()
    print(f"fuzz: {len(cases)} cases, {args.jobs} at a time, timeout {args.timeout:g} s, "
          f"memory cap {args.mem_gb:g} GiB, in {work}", flush=True)
    results: list[Result] = []
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for r in pool.map(lambda ic: runner.one(*ic), enumerate(cases)):
            results.append(r)
            if args.verbose or r.verdict == "broken":
                print(f"{r.verdict.upper():7s} [{r.case.kind}] {r.case.name} ({r.seconds:.1f} s)"
                      f": {r.why}", flush=True)
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    print(f"\n{'kind':10s} {'cases':>6s} {'kept':>6s} {'broken':>7s} {'skipped':>8s}")
    for k in kinds:
        rs = [r for r in results if r.case.kind == k]
        if rs:
            n = {v: sum(r.verdict == v for r in rs) for v in ("kept", "broken", "skipped")}
            print(f"{k:10s} {len(rs):6d} {n['kept']:6d} {n['broken']:7d} {n['skipped']:8d}")
    tot = {v: sum(r.verdict == v for r in results) for v in ("kept", "broken", "skipped")}
    print(f"{'all':10s} {len(results):6d} {tot['kept']:6d} {tot['broken']:7d} "
          f"{tot['skipped']:8d}")
    print(f"fuzz: {len(results)} cases: {tot['kept']} kept, {tot['broken']} broken, "
          f"{tot['skipped']} skipped, in {time.monotonic() - t0:.0f} s")
    if args.json:
        Path(args.json).write_text(json.dumps(
            [{"name": r.case.name, "kind": r.case.kind, "verdict": r.verdict, "why": r.why,
              "rc": r.rc, "seconds": round(r.seconds, 2)} for r in results], indent=1))
    return 1 if tot["broken"] else 0


if __name__ == "__main__":
    sys.exit(main())
