"""swarm.show.figures fit for a paper (docs/view.md): PNG/PDF/SVG at a chosen dpi, units on every
axis, nothing clipped (every text inside the figure), a leg colour cycle distinct past 10
legs, direction arrows on the flown paths, and on a DEM a hillshade and a stated vertical
exaggeration."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from dem_scene import write_dem_scenario  # noqa: E402
from matplotlib.image import AxesImage  # noqa: E402
from matplotlib.patches import FancyArrowPatch  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Text3D  # noqa: E402

import swarm  # noqa: E402
from swarm.cli import main  # noqa: E402
from swarm.show import figures  # noqa: E402


@pytest.fixture(scope="module")
def paper_mission():
    return swarm.plan_mission(swarm.load_scenario("yan2024"), refine="nlp",
                              refine_starts=("pso",), pso_seeds=1)


@pytest.fixture(scope="module")
def dem_mission(tmp_path_factory):
    toml = write_dem_scenario(tmp_path_factory.mktemp("dem"))
    return swarm.plan_mission(swarm.load_scenario(toml))


@pytest.fixture(scope="module")
def many_legs():
    """Twelve fires: colours must not repeat."""
    sc = swarm.random_scenario(4, n_hills=4, n_fires=12, narrow=0.0, blockers=0.0)
    assert len(sc.fires) == 12
    return swarm.plan_mission(sc, iterations=30)


def all_figures(m):
    return {"terrain": figures.terrain_figure(m.scenario.terrain, m.scenario.workspace,
                                              m.scenario, "t"),
            "paths_3d": figures.paths_3d_figure(m),
            "paths_top": figures.paths_top_figure(m),
            "convergence": figures.convergence_figure(m),
            "allocation": figures.allocation_figure(m.fires, m.uavs)}


def clipped_texts(fig):
    """What is drawn outside the figure (1 px of slack): the tight box of each axes (its
    labels, tick labels, title, legend) and of each figure-level text and legend, as
    matplotlib computes them from the drawn artists. Labels placed in 3-D data space
    (``Text3D``, the fire names) are projected only while drawn, so their boxes mean
    nothing here and are left out; the 3-D axes' own labels and ticks are checked."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    W, H = fig.bbox.width, fig.bbox.height
    bad = []
    hidden = [t for t in fig.findobj(Text3D) if t.get_in_layout()]
    for t in hidden:
        t.set_in_layout(False)
    try:
        boxes = [(ax.get_label() or type(ax).__name__, ax.get_tightbbox(r)) for ax in fig.axes]
        boxes += [(t.get_text(), t.get_window_extent(r)) for t in fig.texts if t.get_text()]
        boxes += [("legend", lg.get_window_extent(r)) for lg in fig.legends]
    finally:
        for t in hidden:
            t.set_in_layout(True)
    for name, b in boxes:
        if b is not None and (b.x0 < -1 or b.y0 < -1 or b.x1 > W + 1 or b.y1 > H + 1):
            bad.append((name, tuple(np.round(b.extents))))
    return bad


def test_leg_colours_stay_distinct():
    for n in (5, 10, 12, 20, 33):
        c = figures.leg_colours(n)
        assert len(c) == n and len(set(c)) == n
    assert figures.leg_colours(10) == figures.leg_colours(20)[:10]


def test_length_unit_from_scale_and_units():
    assert figures.length_unit("m", 1.0, 100) == figures.LengthUnit("m", 1.0)
    assert figures.length_unit("m", 1.0, 12_000) == figures.LengthUnit("km", 1e-3)
    assert figures.length_unit("cell", 30.0, 100) == figures.LengthUnit("m", 30.0)
    assert figures.length_unit("cell", 30.0, 400) == figures.LengthUnit("km", 0.03)
    assert figures.length_unit("unit", 1.0, 1e6) == figures.LengthUnit("unit", 1.0)
    assert figures.length_unit("m", 1.0, 12_000, km=False).label == "m"


def test_paper_figures_have_units_arrows_and_nothing_clipped(paper_mission):
    for name, fig in all_figures(paper_mission).items():
        assert clipped_texts(fig) == [], name
        for ax in fig.axes:
            if ax.get_label() == "<colorbar>":
                assert "(m)" in ax.get_ylabel(), name
                continue
            labels = [ax.get_xlabel(), ax.get_ylabel()]
            if hasattr(ax, "get_zlabel"):
                labels.append(ax.get_zlabel())
            assert all(labels), (name, labels)
            if name in ("terrain", "paths_3d", "paths_top"):
                assert all(lab.endswith("(m)") for lab in labels), (name, labels)
        assert fig.get_layout_engine().__class__.__name__ == "ConstrainedLayoutEngine"
        plt.close(fig)
    top = figures.paths_top_figure(paper_mission)
    arrows = [t.arrow_patch for t in top.axes[0].texts
              if isinstance(getattr(t, "arrow_patch", None), FancyArrowPatch)]
    assert len(arrows) >= 2 * len(paper_mission.legs)
    # one colour per leg: the leg's own
    assert len({tuple(np.round(a.get_edgecolor(), 3)) for a in arrows}) == \
        len(paper_mission.legs)
    f3 = figures.paths_3d_figure(paper_mission)
    assert len(f3.axes[0].findobj(Line3DCollection)) >= len(paper_mission.legs)  # quivers
    plt.close("all")


def test_many_legs_get_distinct_colours(many_legs):
    fig = figures.paths_top_figure(many_legs)
    ax = fig.axes[0]
    solid = [line for line in ax.get_lines() if line.get_linestyle() == "-"
             and line.get_label().startswith("P")]
    assert len(solid) == 12
    assert len({line.get_color() for line in solid}) == 12
    assert clipped_texts(fig) == []
    conv = figures.convergence_figure(many_legs)
    assert len({line.get_color() for line in conv.axes[0].get_lines()}) == 12
    assert clipped_texts(conv) == []
    plt.close("all")


def test_formats_and_dpi(paper_mission, tmp_path):
    magic = {"png": b"\x89PNG", "pdf": b"%PDF", "svg": b"<?xml"}
    for fmt in figures.FORMATS:
        files = figures.save_all(paper_mission, tmp_path / fmt, dpi=72, fmt=fmt)
        assert [f.suffix for f in files] == [f".{fmt}"] * 6
        for f in files:
            assert f.read_bytes()[:5].startswith(magic[fmt]), f
    from PIL import Image

    w72 = Image.open(tmp_path / "png" / "fig10_convergence.png").size
    figures.save_all(paper_mission, tmp_path / "hi", dpi=144)
    w144 = Image.open(tmp_path / "hi" / "fig10_convergence.png").size
    assert w144[0] == pytest.approx(2 * w72[0], abs=2)
    with pytest.raises(ValueError, match="format"):
        figures.save_all(paper_mission, tmp_path, fmt="jpg")
    with pytest.raises(ValueError, match="dpi"):
        figures.save_all(paper_mission, tmp_path, dpi=0)


def test_dem_figures_hillshade_and_exaggeration(dem_mission, tmp_path):
    files = figures.save_all(dem_mission, tmp_path)
    assert files[0].name == "fig03_dem_hillshade.png"
    f3 = figures.hillshade_figure(dem_mission.scenario)
    assert f3.axes[0].findobj(AxesImage), "the DEM is drawn as a shaded image"
    assert "hillshaded" in f3.axes[0].get_title()
    assert clipped_texts(f3) == []
    fig = figures.paths_3d_figure(dem_mission)
    ve = figures.vertical_exaggeration(dem_mission.scenario.terrain,
                                       dem_mission.scenario.workspace)
    assert ve > 1 and f"vertical exaggeration x{ve:g}" in fig.axes[0].get_title()
    # the box: x and y in true proportion, z stretched by exactly the stated factor
    ax = fig.axes[0]
    bx, by, bz = ax.get_box_aspect()
    ws = dem_mission.scenario.workspace
    z0, z1 = ax.get_zlim()
    assert by / bx == pytest.approx((ws.upper[1] - ws.lower[1]) / (ws.upper[0] - ws.lower[0]))
    assert bz / bx == pytest.approx(ve * (z1 - z0) / (ws.upper[0] - ws.lower[0]), rel=1e-6)
    for name, f in all_figures(dem_mission).items():
        assert clipped_texts(f) == [], name
    plt.close("all")


def test_command_format_and_dpi(tmp_path, capsys):
    assert main(["-q", "mission", "--out", str(tmp_path), "--refine", "none", "--format",
                 "svg", "--dpi", "60"]) == 0
    assert len(list(tmp_path.glob("fig*.svg"))) == 6 and not list(tmp_path.glob("*.png"))
    assert main(["mission", "--out", str(tmp_path), "--dpi", "0"]) == 2
    assert "--dpi" in capsys.readouterr().err


def test_allocation_axes_say_what_a_f_is():
    rows = [{"name": "F1", "area": 11787, "severity": 67, "control": 789729, "method": "grid",
             "uavs": {"proportional": 5, "milp": 5}},
            {"name": "F2", "area": 6692, "severity": 71, "control": 475132, "method": "grid",
             "uavs": {"proportional": 3, "milp": 3}}]
    fig = figures.allocation_figure(rows, 8)
    assert fig.axes[0].get_ylabel() == "A_f: height sum (m$^3$)"
    assert fig.axes[1].get_ylabel() == "S_f: peak height (m)"
    assert [ax.get_xlabel() for ax in fig.axes] == ["fire"] * 4
    assert fig.axes[3].get_ylabel() == "UAVs" and clipped_texts(fig) == []
    outline = [dict(r, method="outline") for r in rows]
    outline[1]["control"] = None  # a fire not assessed keeps its place and says so
    fig = figures.allocation_figure(outline, 8)
    assert fig.axes[0].get_ylabel() == "A_f: outline area (m$^2$)"
    assert any(t.get_text() == "not\nassessed" for t in fig.axes[2].texts)
    assert fig.axes[2].get_xlim() == pytest.approx((-0.6, 1.6))
    plt.close("all")
