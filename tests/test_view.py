"""swarm.show.view and `fireswarm view` / `mission --view`, opened in a real browser: Debian's
chromium driven headless by playwright (docs/view.md). The HTML must load from file://
with no JavaScript error, hold the expected traces, animate the UAVs of a timed mission,
show a non-blank scene (pixel variance of the screenshot) and, for a georeferenced DEM
mission, a map tab."""

import json
import os
from pathlib import Path

import numpy as np
import pytest
from dem_scene import add_timing, write_dem_scenario

from swarm.cli import main
from swarm.show.view import FRAMES, ViewError, map_figure, scene_figure, view_html, write_view

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


# --------------------------------------------------------------------------------------------
# missions, written by the command itself


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    assert main(["-q", "mission", "--out", str(out), "--view"]) == 0
    return out


@pytest.fixture(scope="module")
def dem_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("dem")
    toml = write_dem_scenario(folder)
    out = folder / "out"
    assert main(["-q", "mission", "--scenario", str(toml), "--out", str(out), "--view"]) == 0
    return out


def expected_scene_traces(m):
    """Surface, fires, start, bases?, each leg's PSO and refined, dispatch tracks, marker."""
    sc = m["scenario"]
    n = 1 + 1 + 1 + (1 if (sc.get("fleet") or {}).get("base") else 0)
    n += sum(1 + (1 if leg.get("refined", {}).get("samples") else 0) for leg in m["legs"])
    n += len(m.get("dispatch", []))
    timed = m.get("dispatch") or all("trajectory" in leg for leg in m["legs"])
    return n + (1 if timed else 0)


def expected_map_traces(m):
    """Each leg's flown path, fires, start, bases?, dispatch tracks, marker (timed)."""
    bases = 1 if (m["scenario"].get("fleet") or {}).get("base") else 0
    timed = m.get("dispatch") or all("trajectory" in leg for leg in m["legs"])
    return len(m["legs"]) + 2 + bases + len(m.get("dispatch", [])) + (1 if timed else 0)


# --------------------------------------------------------------------------------------------
# the browser


@pytest.fixture(scope="module")
def browser():
    if not Path(CHROMIUM).exists():
        if os.environ.get("CI") == "true":  # .ci/run installs it: a CI run never skips
            pytest.fail(f"chromium not installed at {CHROMIUM} under CI")
        pytest.skip(f"chromium not installed at {CHROMIUM} (CI installs it: apt-get install "
                    "chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


class Page:
    """One HTML file opened in the browser, with every JS error and console error kept."""

    def __init__(self, browser, html: Path):
        self.errors = []
        self.page = browser.new_page(viewport={"width": 1400, "height": 1000})
        self.page.on("pageerror", lambda e: self.errors.append(f"pageerror: {e}"))
        self.page.on("console", lambda m: self.errors.append(f"console: {m.text}")
                     if m.type == "error" else None)
        self.page.goto(html.resolve().as_uri())
        self.page.wait_for_function(
            "() => { const g = document.querySelector('.js-plotly-plot');"
            " return g && g._fullLayout && g.data; }", timeout=60_000)
        self.page.wait_for_timeout(800)  # WebGL draws the scene after newPlot resolves

    def js(self, code):
        return self.page.evaluate(code)

    def traces(self):
        return self.js("Array.from(document.querySelectorAll('.js-plotly-plot'))"
                       ".map(g => g.data.length)")

    def shot(self, path: Path):
        self.page.screenshot(path=str(path))
        return path

    def close(self):
        self.page.close()


def not_blank(png: Path, min_var: float = 200.0, min_colours: int = 200):
    """The screenshot shows something: pixel variance and distinct colours well above a page
    that is white but for a header."""
    from PIL import Image, ImageStat

    img = Image.open(png).convert("RGB")
    var = ImageStat.Stat(img).var
    colours = len(img.getcolors(maxcolors=1 << 20) or ())
    assert min(var) > min_var and colours > min_colours, (png, var, colours)
    return var, colours


def plot_region(png: Path, out: Path, box=(0, 120, 1400, 860)):
    """The part of the screenshot with the plot (the scene itself, without the table)."""
    from PIL import Image

    Image.open(png).crop(box).save(out)
    return out


# --------------------------------------------------------------------------------------------
# tests


@pytest.mark.slow
def test_paper_mission_view_opens_without_errors(paper_run, browser, tmp_path):
    html = paper_run / "mission.html"
    assert html.exists() and html.stat().st_size > 3_000_000  # plotly.js is inlined
    assert "cdn.plot.ly" not in html.read_text()[:2000]
    m = json.loads((paper_run / "mission.json").read_text())
    page = Page(browser, html)
    try:
        assert page.errors == []
        n = expected_scene_traces(m)  # the paper's mission is timed and dispatched now
        # + the bases, every member's track and the animated markers
        assert len(m["dispatch"]) == 20 and n == 13 + 1 + 20 + 1
        assert page.js("document.querySelector('.js-plotly-plot').data.length") == n
        assert page.traces() == [n]  # not georeferenced: no map tab
        names = page.js("document.querySelector('.js-plotly-plot').data.map(t => t.name)")
        assert "P1 start→F1 PSO" in names and "P5 F4→F5 nlp" in names
        groups = page.js("document.querySelector('.js-plotly-plot').data"
                         ".map(t => t.legendgroup || '')")
        assert groups.count("leg0") == 2  # PSO and refined toggle together
        shot = page.shot(tmp_path / "paper.png")
        not_blank(plot_region(shot, tmp_path / "paper_plot.png"))
    finally:
        page.close()


@pytest.mark.slow
def test_dem_mission_view_and_map(dem_run, browser, tmp_path):
    html = dem_run / "mission.html"
    m = json.loads((dem_run / "mission.json").read_text())
    page = Page(browser, html)
    try:
        assert page.errors == []
        assert page.traces() == [expected_scene_traces(m), expected_map_traces(m)]
        title = page.js("document.querySelector('.js-plotly-plot')._fullLayout.title.text")
        assert "vertical exaggeration ×" in title
        aspect = page.js("document.querySelector('.js-plotly-plot')._fullLayout.scene"
                         ".aspectratio")
        ws = m["scenario"]["workspace"]
        ex = ws["upper"][0] - ws["lower"][0]
        ey = ws["upper"][1] - ws["lower"][1]
        assert aspect["y"] / aspect["x"] == pytest.approx(ey / ex, rel=1e-6)
        not_blank(plot_region(page.shot(tmp_path / "dem_scene.png"), tmp_path / "dem_3d.png"))
        page.page.click("button[data-tab='tab-map']")
        page.page.wait_for_timeout(800)
        assert page.js("document.getElementById('tab-map').offsetWidth") > 1000
        # the hillshade is an image under the axes, placed in lon/lat
        img = page.js("document.getElementById('plot-map')._fullLayout.images[0]")
        assert img["source"].startswith("data:image/png;base64,") and img["layer"] == "below"
        x = page.js("Array.from(document.getElementById('plot-map')._fullData[0].x)")
        assert all(-84.33 < v < -84.26 for v in x)  # the legs' longitudes (Tennessee)
        not_blank(plot_region(page.shot(tmp_path / "dem_map.png"), tmp_path / "dem_map2.png"))
        assert page.errors == []
    finally:
        page.close()


@pytest.mark.slow
def test_timed_mission_animates_every_uav(dem_run, browser, tmp_path):
    """Tomorrow's mission.json (legs with trajectories, a fleet base, a dispatch list):
    `fireswarm view` draws the tracks and a marker per UAV that moves with the slider."""
    m = add_timing(json.loads((dem_run / "mission.json").read_text()), n_uavs=4)
    src = tmp_path / "timed.json"
    src.write_text(json.dumps(m))
    out = tmp_path / "timed.html"
    assert main(["-q", "view", str(src), "--out", str(out)]) == 0
    page = Page(browser, out)
    try:
        assert page.errors == []
        n = expected_scene_traces(m)
        assert page.traces() == [n, expected_map_traces(m)]
        gd = "document.querySelector('.js-plotly-plot')"
        assert page.js(f"{gd}._transitionData._frames.length") == FRAMES
        assert page.js(f"{gd}.layout.sliders[0].steps.length") == FRAMES
        assert page.js(f"{gd}.layout.updatemenus[0].buttons[0].label").endswith("play")
        assert page.js(f"{gd}.data[{n - 1}].name") == "UAVs at time t"
        assert page.js(f"{gd}._fullData[{n - 1}].x.length") == 1 + 4  # and the locator
        # the flown paths carry time and speed in their hover
        flown = page.js(f"{gd}.data.filter(t => (t.hovertemplate || '').includes('speed'))"
                        ".length")
        assert flown == len(m["legs"])
        # jump to the last frame: every UAV has reached its station, the locator its last fire
        last = page.js(f"{gd}._transitionData._frames[{FRAMES - 1}].name")
        moved = page.page.evaluate(
            "([gd, name, k]) => { const g = document.querySelector(gd); return Plotly.animate("
            "g, [name], {mode: 'immediate', frame: {duration: 0, redraw: true}, transition: "
            "{duration: 0}}).then(() => ['x', 'y', 'z'].map(a => Array.from(g._fullData[k][a]))); }",
            [".js-plotly-plot", last, n - 1])
        end = np.array(moved).T
        stations = np.array([d["station"] for d in m["dispatch"]])
        np.testing.assert_allclose(end[1:], stations, atol=1e-6)  # metres (scale 1)
        np.testing.assert_allclose(end[0], m["legs"][-1]["to"], atol=1e-6)
        page.page.wait_for_timeout(500)
        not_blank(plot_region(page.shot(tmp_path / "timed.png"), tmp_path / "timed_plot.png"))
        assert page.errors == []
    finally:
        page.close()


def _tiny_mission(**scenario):
    """A mission of the first format (no schema key): no fires table, no refinement, no
    trajectories, no geo; the samples are what the reader requires."""
    sc = {"name": "tiny", "workspace": {"lower": [0, 0, 0], "upper": [10, 10, 10]},
          "terrain": {"kind": "gaussian_hills",
                      "hills": [{"center": [5, 5], "height": 3, "spread": [2, 2]}]},
          "start": {"position": [0, 0, 1]}, "fires": [{"name": "F1", "position": [9, 9, 1]}]}
    sc.update(scenario)
    return {"scenario": sc,
            "legs": [{"from": [0, 0, 1], "to": [9, 9, 1], "target": "F1",
                      "pso": {"samples": [[0, 0, 1], [3, 3, 5], [6, 6, 5], [9, 9, 1]],
                              "length": 14.0, "feasible": True}}]}


def test_view_reads_a_first_format_mission():
    m = _tiny_mission()
    fig = scene_figure(m)
    assert [t.type for t in fig.data] == ["surface", "scatter3d", "scatter3d", "scatter3d"]
    assert len(fig.data[3].x) == 4  # the samples
    assert map_figure(m) is None
    assert "<!DOCTYPE html>" in view_html(m)


@pytest.mark.parametrize("change, match", [
    # issue 20: the view read mission.json by itself and drew what it could; it now reads it
    # through the export's versioned reader and refuses what that refuses
    (lambda m: m.update(schema=99), r"schema: unsupported version .*got 99"),
    (lambda m: m.update(legs="abc"), r"legs: expected a non-empty list of legs, got 'abc'"),
    (lambda m: m["legs"][0]["pso"].pop("samples"), r"legs\[0\]\.pso\.samples: is required"),
    (lambda m: m["legs"][0]["pso"]["samples"].__setitem__(1, [3, 3, 1e308]),
     r"legs\[0\]\.pso\.samples\[1\]: lies far outside the workspace"),
    (lambda m: m["legs"][0].update({"to": [1, 1, 1]}), r"legs\[0\]\.to: is not fire F1's"),
    (lambda m: m["scenario"].update(fleet={"size": "many"}), r"fleet\.size: must be an integer"),
])
def test_view_refuses_what_the_export_refuses(change, match, tmp_path, capsys):
    from swarm.strategy.missionfile import MissionFormatError

    m = _tiny_mission()
    change(m)
    with pytest.raises(MissionFormatError, match=match):
        view_html(m)
    src = tmp_path / "m.json"
    src.write_text(json.dumps(m))
    assert main(["view", str(src)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("fireswarm: error: m.json: ")
    assert main(["export", str(src), "--origin", "46,7,0"]) == 2  # the same line
    assert capsys.readouterr().err == err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.json"]


def test_scenario_units_and_scale_label_the_axes():
    m = _tiny_mission(units="cell", scale=30.0,
                      workspace={"lower": [0, 0, 0], "upper": [400, 400, 60]},
                      terrain={"kind": "gaussian_hills",
                               "hills": [{"center": [200, 200], "height": 30,
                                          "spread": [50, 50]}]})
    fig = scene_figure(m)
    assert fig.layout.scene.xaxis.title.text == "x east (km)"  # 400 cells of 30 m = 12 km
    assert fig.layout.scene.zaxis.title.text == "z (m)"
    assert fig.layout.scene.xaxis.range == (0.0, 12.0)


def test_bad_input_is_one_line(tmp_path, capsys):
    from swarm.strategy.missionfile import MissionFormatError

    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["view", str(bad)]) == 2
    assert "not valid JSON" in capsys.readouterr().err
    bad.write_text('{"legs": []}')
    with pytest.raises(MissionFormatError, match="bad.json: scenario: is required"):
        write_view(bad)
    assert main(["view", str(tmp_path / "none.json")]) == 2
    assert main(["view", str(bad), "--exaggeration", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(e.startswith("fireswarm: error:") for e in err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json"]


@pytest.mark.parametrize("x", ["inf", "nan", "-1", "0", "1e308"])
def test_exaggeration_must_be_a_finite_positive_number(tmp_path, capsys, x):
    # issue 20: --exaggeration inf wrote a page titled "x inf" and exited 0
    src = tmp_path / "m.json"
    src.write_text(json.dumps(_tiny_mission()))
    assert main(["view", str(src), "--exaggeration", x]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fireswarm: error: --exaggeration: need a number in (0, 1000]")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.json"]
    with pytest.raises(ViewError):
        scene_figure(_tiny_mission(), exaggeration=float(x))


def _geo_mission():
    return {"scenario": {"name": "alps", "scale": 10.0,
                         "workspace": {"lower": [0, 0, 0], "upper": [100, 100, 100]},
                         "terrain": {"kind": "gaussian_hills",
                                     "hills": [{"center": [50, 50], "height": 40,
                                                "spread": [10, 10]}]},
                         "start": {"position": [0, 0, 0]},
                         "fires": [{"name": "F1", "position": [90, 90, 5]}],
                         "geo": {"origin": [46.25, 7.10, 900.0]}},
            "legs": [{"from": [0, 0, 0], "to": [90, 90, 5], "source": "start", "target": "F1",
                      "pso": {"samples": [[0, 0, 0], [45, 45, 60], [90, 90, 5]],
                              "length": 140.0, "feasible": True}}]}


def test_georeferenced_analytic_mission_gets_a_map():
    """A Gaussian-hill mission with a [geo] origin: the map tab places the route through
    swarm.exports.export.to_geodetic (ENU about the origin today)."""
    m = _geo_mission()
    fig = map_figure(m)
    lat, lon = np.array(fig.data[0].y), np.array(fig.data[0].x)
    assert lat[0] == pytest.approx(46.25) and lon[0] == pytest.approx(7.10)
    # 900 m east and north of the origin (90 units of 10 m)
    assert (lat[-1] - 46.25) * 111_200 == pytest.approx(900, rel=0.01)
    assert (lon[-1] - 7.10) * 111_320 * np.cos(np.radians(46.25)) == pytest.approx(900, rel=0.01)
    assert fig.layout.xaxis.title.text == "longitude (° E)"
    assert [im.name for im in fig.layout.images] == ["hillshade"] and not fig.layout.updatemenus


@pytest.fixture()
def tile_server():
    """A local XYZ tile server (every tile one flat PNG) standing in for the web."""
    import http.server
    import io
    import threading

    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (256, 256), (210, 225, 255)).save(buf, "PNG")
    png, hits = buf.getvalue(), []

    class Tiles(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802 (http.server's name)
            hits.append(self.path)
            self.send_response(200)
            self.send_header("Content-Type", "image/png")
            self.send_header("Access-Control-Allow-Origin", "*")
            self.end_headers()
            self.wfile.write(png)

        def log_message(self, *args):
            pass

    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Tiles)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{srv.server_address[1]}/{{z}}/{{x}}/{{y}}.png", hits
    srv.shutdown()
    srv.server_close()


def test_web_tiles_are_fetched_only_when_asked(browser, tile_server, tmp_path):
    url, hits = tile_server
    m = _geo_mission()
    fig = map_figure(m, tiles=url)
    tiles = [im for im in fig.layout.images if im.name == "tile"]
    assert 1 <= len(tiles) <= 36 and not any(t.visible for t in tiles)
    # the tiles cover the map's box
    lon0, lon1 = fig.layout.xaxis.range
    assert min(t.x for t in tiles) <= lon0 and max(t.x + t.sizex for t in tiles) >= lon1
    out = tmp_path / "tiles.html"
    write_view(m, out, tiles=url)
    page = Page(browser, out)
    try:
        page.page.click("button[data-tab='tab-map']")
        page.page.wait_for_timeout(800)
        assert hits == [] and page.errors == []  # offline by default
        page.js("Plotly.relayout('plot-map', document.getElementById('plot-map').layout"
                ".updatemenus[0].buttons[1].args[0])")
        page.page.wait_for_timeout(1500)
        assert len(hits) == len(tiles) and page.errors == []
        not_blank(plot_region(page.shot(tmp_path / "tiles.png"), tmp_path / "tiles_plot.png"))
    finally:
        page.close()


def test_the_locator_keeps_the_mission_clock_with_the_assessment_holds(paper_run):
    """Issue 21, defect 6: the view chained the legs' own clocks without the ``assess_time``
    hovers, while the dispatch tracks (and mission.json's ``locator``) keep the mission
    clock: the locator flew on 30 s early at every fire. Against the file's own locator
    track, written by the dispatch."""
    from swarm.show.view import _locator_track, _scene

    m = json.loads((paper_run / "mission.json").read_text())
    stored = m["locator"]["trajectory"]
    t_file, p_file = np.asarray(stored["t"]), np.asarray(stored["position"])
    t, p = _locator_track(_scene(m))
    at = m["scenario"]["fleet"].get("assess_time", 30.0)
    assert at > 0 and len(m["legs"]) > 1
    last = m["legs"][-1]["target"]
    assert t[-1] == pytest.approx(m["locator"]["arrive"][last], abs=0.2)  # reached on time
    k = t_file <= t[-1]  # the file's track then holds at the last fire to the dispatch's end
    ours = np.column_stack([np.interp(t_file[k], t, p[:, j]) for j in range(3)])
    assert np.abs(ours - p_file[k]).max() < 0.01 * float(np.ptp(p_file[:, :2]))
    for name, arrive in m["locator"]["arrive"].items():  # holding still while it assesses
        i = np.searchsorted(t, [arrive + 1.0, arrive + at - 1.0])
        if i[1] < len(t):
            np.testing.assert_allclose(p[i[0]], p[i[1]], atol=1e-9, err_msg=name)


def test_the_view_judges_the_flown_path_again(paper_run):
    """Issue 21, defect 6: the view took the flown path from the file's stored verdict; a
    refined path that says "feasible" but runs under the terrain is not flown (the reader's
    rule, swarm.planning.legs.Leg.flown_path, as the export applies it)."""
    from swarm.show.view import _scene

    m = json.loads((paper_run / "mission.json").read_text())
    i = next(k for k, leg in enumerate(m["legs"]) if leg.get("refined", {}).get("feasible"))
    assert _scene(m).flown[i] == "refined"
    r = m["legs"][i]["refined"]
    s = np.asarray(r["samples"])
    s[1:-1, 2] -= 40.0  # through the hills, the verdict left "feasible": true
    r["samples"] = s.tolist()
    scene = _scene(m)
    assert scene.legs[i].flown == "refined"  # what the file says ...
    assert scene.flown[i] == "pso"            # ... is not what the view shows as flown


# --------------------------------------------------------------------------------------------
# a monitored horizon: the perimeters of each cycle growing with the UAVs


@pytest.fixture(scope="module")
def monitored(tmp_path_factory):
    from monitor_mission import write_monitored

    return write_monitored(tmp_path_factory.mktemp("monitor"))


def stored_position(m, uav, t):
    """Where mission.json puts member ``uav`` (a number) at mission time ``t``, read plainly:
    the stored flight (its dispatch, then its cycle flights) under way at ``t``, linearly
    interpolated, else where the last one before ``t`` ended (the first's start before)."""
    d = [e["trajectory"] for e in m["dispatch"] if e["uav"] == uav]  # none for a spare
    flights = d + [f["trajectory"] for c in m["cycles"] for f in c["flights"]
                   if f["uav"] == f"uav{uav}"]
    flights.sort(key=lambda f: f["t"][0])
    begun = [f for f in flights if f["t"][0] <= t]
    if not begun:
        return np.asarray(flights[0]["position"][0], float)
    f = begun[-1]
    tt, p = np.asarray(f["t"], float), np.asarray(f["position"], float)
    if t >= tt[-1]:
        return p[-1]
    return np.array([np.interp(t, tt, p[:, j]) for j in range(3)])


def stored_perimeters(m, t):
    """Per fire, the GeoJSON perimeter of the latest cycle at or before mission time ``t``."""
    out = {}
    for c in m["cycles"]:
        if c["mission_time"] <= t + 1e-6:
            out.update(c["perimeters"])
    return out


def _rings_of(xs, ys):
    """Plotly's None-separated line as a list of (K, 2) rings."""
    rings, cur = [], []
    for x, y in zip(xs, ys):
        if x is None:
            if cur:
                rings.append(np.array(cur, float))
            cur = []
        else:
            cur.append((x, y))
    if cur:
        rings.append(np.array(cur, float))
    return rings


@pytest.mark.slow
def test_monitored_mission_animates_perimeters_with_the_uavs(monitored, browser, tmp_path):
    """`fireswarm view` of a `fireswarm monitor` mission, in chromium: on both tabs, at a
    mid-horizon frame and a later one, the perimeter in the page is the stored perimeter of
    the latest cycle (its lon/lat vertices exactly on the map; draped on the terrain in 3-D,
    every stored vertex kept and the same area in the DEM's own frame by pyproj), and every
    member's marker is where its stored trajectories put it at that time."""
    import pyproj
    import shapely

    src, _ = monitored
    m = json.loads(src.read_text())
    out = tmp_path / "monitor.html"
    assert main(["-q", "view", str(src), "--out", str(out)]) == 0
    to_local = pyproj.Transformer.from_crs("EPSG:4326", m["geo"]["crs"], always_xy=True)
    page = Page(browser, out)
    try:
        assert page.errors == []
        # the animation's clock: from the locator's take-off to the horizon's end, or to the
        # last stored sample when a flight (back to a pad) ends after it
        horizon = max([m["scenario"]["spread"]["horizon"]]
                      + [e["trajectory"]["t"][-1] for e in m["dispatch"]]
                      + [f["trajectory"]["t"][-1] for c in m["cycles"] for f in c["flights"]])
        checked = {"perimeter": 0, "moving": 0}
        for tab in ("scene", "map"):
            if tab == "map":
                page.page.click("button[data-tab='tab-map']")
            gd = f"#plot-{tab}"
            assert page.js(f"document.querySelector('{gd}')._transitionData._frames.length"
                           ) == FRAMES
            for k in (FRAMES // 2, int(0.75 * FRAMES)):
                t = k * horizon / (FRAMES - 1)
                got = page.page.evaluate(
                    "([sel, k]) => { const g = document.querySelector(sel); const fr = "
                    "g._transitionData._frames[k]; return Plotly.animate(g, [fr.name], {mode: "
                    "'immediate', frame: {duration: 0, redraw: true}, transition: {duration: "
                    "0}}).then(() => [fr.name, g._fullData.map(d => ({name: d.name, meta: "
                    "(g.data[d.index] || {}).meta || '', text: d.text, x: Array.from(d.x || []), y: "
                    "Array.from(d.y || []), z: Array.from(d.z || [])}))]); }", [gd, k])
                name, data = got
                assert float(name) == pytest.approx(t, abs=0.05)
                want = stored_perimeters(m, t)
                for fire in ("F1", "F2"):
                    tr = next(d for d in data if d["name"].startswith("forecast perimeters")
                              and d["meta"] == fire)
                    rings = _rings_of(tr["x"], tr["y"])
                    if fire not in want:
                        assert rings == []
                        continue
                    geo = [np.asarray(r, float) for poly in want[fire]["coordinates"]
                           for r in poly]
                    assert len(rings) == len(geo)
                    for r, g in zip(rings, geo):
                        if tab == "map":  # the stored lon/lat, vertex for vertex
                            assert r.shape == g.shape
                            np.testing.assert_allclose(r, g, rtol=0, atol=1e-12)
                        else:  # draped: the stored vertices kept, the same area (m²)
                            gx, gy = to_local.transform(g[:, 0], g[:, 1])
                            gl = np.column_stack([gx, gy])
                            assert len(r) >= len(g)
                            near = np.min(np.linalg.norm(r[:, None] - gl[None], axis=2), axis=0)
                            assert near.max() < 1e-6
                            assert shapely.Polygon(r).area == pytest.approx(
                                shapely.Polygon(gl).area, rel=1e-9)
                        checked["perimeter"] += 1
                mk = next(d for d in data if d["name"] == "UAVs at time t")
                for i, label in enumerate(mk["text"]):
                    if label == "locator":
                        continue
                    uav = int(label.split()[1].split("→")[0])
                    p = stored_position(m, uav, t)
                    if tab == "scene":
                        np.testing.assert_allclose([mk["x"][i], mk["y"][i], mk["z"][i]], p,
                                                   atol=1e-6)
                    else:
                        lon, lat = to_local.transform(p[0], p[1], direction="INVERSE")
                        np.testing.assert_allclose([mk["x"][i], mk["y"][i]], [lon, lat],
                                                   atol=1e-9)
                    checked["moving"] += int(any(
                        f["trajectory"]["t"][0] < t < f["trajectory"]["t"][-1]
                        for c in m["cycles"] for f in c["flights"] if f["uav"] == f"uav{uav}"))
            page.page.wait_for_timeout(500)
            not_blank(plot_region(page.shot(tmp_path / f"{tab}.png"),
                                  tmp_path / f"{tab}_plot.png"))
        # both tabs, both frames: F1 at mid-horizon, F1 and F2 later, a member in flight
        assert checked["perimeter"] >= 2 * 3 and checked["moving"] >= 1, checked
        assert page.errors == []
    finally:
        page.close()
