"""Screenshots of `fireswarm view`'s page at one instant of its animation, both tabs: the
3-D scene and the map (docs/monitor.md). Headless chromium (Debian's /usr/bin/chromium)
driven by playwright, as tests/test_view.py does; the page is moved to the frame nearest
``--at`` (a fraction of the animation's clock) on each tab before it is shot.

    fireswarm view run/mission.json                       # run/mission.html
    python experiments/view_screenshot.py run/mission.html docs/monitor_view --at 0.5
    # -> docs/monitor_view.png (3-D scene) and docs/monitor_view_map.png (map tab)
"""

from __future__ import annotations

import argparse
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
        "--disable-background-networking"]

_GOTO = """([sel, at]) => { const g = document.querySelector(sel);
  const fr = g._transitionData._frames; const k = Math.round(at * (fr.length - 1));
  return Plotly.animate(g, [fr[k].name], {mode: 'immediate', frame: {duration: 0,
    redraw: true}, transition: {duration: 0}})
    .then(() => Plotly.relayout(g, {'sliders[0].active': k})).then(() => fr[k].name); }"""


def main(argv=None) -> list[Path]:
    from playwright.sync_api import sync_playwright

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("html", type=Path)
    ap.add_argument("stem", type=Path, help="writes STEM.png and STEM_map.png")
    ap.add_argument("--at", type=float, default=0.5, help="fraction of the clock (0-1)")
    ap.add_argument("--width", type=int, default=1400)
    ap.add_argument("--height", type=int, default=880)
    a = ap.parse_args(argv)
    out = []
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = b.new_page(viewport={"width": a.width, "height": a.height})
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(a.html.resolve().as_uri())
        page.wait_for_function("() => { const g = document.querySelector('.js-plotly-plot');"
                               " return g && g._fullLayout && g.data; }", timeout=120_000)
        for tab, suffix in (("scene", ""), ("map", "_map")):
            if tab == "map":
                page.click("button[data-tab='tab-map']")
                page.wait_for_timeout(800)
            name = page.evaluate(_GOTO, [f"#plot-{tab}", a.at])
            page.wait_for_timeout(1500)  # WebGL draws after the frame resolves
            path = a.stem.with_name(a.stem.name + suffix + ".png")
            page.screenshot(path=str(path))
            print(f"{path}: {tab} at mission time {float(name):.0f} s")
            out.append(path)
        b.close()
    if errors:
        raise SystemExit(f"page errors: {errors}")
    return out


if __name__ == "__main__":
    main()
