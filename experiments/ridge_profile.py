"""The figure of docs/model.md and docs/real-terrain.md ("Clear on a DEM"): a ridge profile
along a planned leg on the Jacksboro tile at every third post (~270 m cells, steep and
coarse), with the DEM's posts, the bilinear reading between them, the envelope the check
proves against (the highest of the 4 posts around each point), the surface the NLP plans on,
the surface before the posts rule (the DEM warped bilinearly and fitted with a bicubic
spline), and the flown path.

    python experiments/ridge_profile.py            # writes docs/ridge_profile.png
"""

from __future__ import annotations

import argparse
import importlib.util
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def _bench():
    spec = importlib.util.spec_from_file_location("bench_dem", HERE / "bench_dem.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main(argv=None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(HERE.parent / "docs" / "ridge_profile.png"))
    ap.add_argument("--leg", type=int, default=3, help="which leg (0 = start -> F1)")
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import swarm
    from swarm.strategy.mission import plan_mission

    b = _bench()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        dem = b.decimated_dem(b.JACKSBORO.with_suffix(".tif"), tmp / "coarse.tif", 3)
        d = b._toml(b.JACKSBORO)
        pts = [("start", *d["start"]["latlon"], d["start"].get("agl", 0.0))]
        pts += [(f["name"], *f["latlon"], f.get("agl", 0.0)) for f in d["fires"]]
        sc = swarm.load_scenario(b.write_scenario(tmp, dem, pts, 40.0, "coarse"))
        m = plan_mission(sc, seed=0, refine="nlp", timing=False)
        leg = m.legs[args.leg]
        old = b.legacy_terrain(sc.terrain)
        hm = sc.terrain
        env = hm.envelope
        path = leg.best_path.dense(5.0)
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path[:, :2], axis=0),
                                                            axis=1))])
        x, y = path[:, 0], path[:, 1]
        E, S, B = env.height(x, y), hm.height(x, y), env.ground(x, y)
        L = old.height(x, y)
        # the posts within half a cell of the track, at their nearest point of it
        import rasterio
        from pyproj import Transformer

        with rasterio.open(dem) as src:
            z = src.read(1).astype(float)
            tr = src.transform
        rows, cols = np.mgrid[0:z.shape[0], 0:z.shape[1]]
        lon = tr.c + tr.a * (cols + 0.5)
        lat = tr.f + tr.e * (rows + 0.5)
        to = Transformer.from_crs("EPSG:4326", hm.frame.crs, always_xy=True)
        px, py = to.transform(lon.ravel(), lat.ravel())
        px, py = np.asarray(px), np.asarray(py)
        near = ((px > x.min() - 300) & (px < x.max() + 300) & (py > y.min() - 300)
                & (py < y.max() + 300))
        px, py, pz = px[near], py[near], z.ravel()[near]
        dist = np.hypot(px[:, None] - x[None, :], py[:, None] - y[None, :])
        k = dist.argmin(axis=1)
        keep = dist[np.arange(len(k)), k] < 0.5 * hm.cell
    c = sc.planner.clearance
    fig, ax = plt.subplots(figsize=(10, 4.8), dpi=120)
    ax.plot(s, B, color="0.55", lw=1.0, label="bilinear reading between the posts")
    ax.plot(s, L, color="tab:orange", lw=1.0, ls="--",
            label="before: bilinear warp + bicubic spline (what was proven against)")
    ax.plot(s, E, color="black", lw=1.2, drawstyle="steps-mid",
            label="envelope the check proves against: highest of the 4 posts around")
    ax.plot(s, S, color="tab:blue", lw=1.2, label="upper spline the NLP plans on")
    ax.plot(s, E + c, color="black", lw=0.8, ls=":", label=f"envelope + clearance ({c:g} m)")
    ax.plot(s, path[:, 2], color="tab:red", lw=1.6, label="flown path (PSO + IPOPT)")
    ax.scatter(s[k[keep]], pz[keep], s=14, color="black", zorder=5,
               label="DEM posts within half a cell of the track")
    ax.set_xlabel(f"distance along the leg {leg.source} -> {leg.target} (m)")
    ax.set_ylabel("height (m above mean sea level)")
    ax.set_title("Jacksboro at every third post (~270 m cells): the ground and the surfaces "
                 "along a planned leg", fontsize=10)
    ax.legend(fontsize=7, loc="lower left", framealpha=0.9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    out = Path(args.out)
    fig.savefig(out)
    print(f"wrote {out}: leg {leg.source} -> {leg.target}, {leg.best_path.length:.1f} m; "
          f"along it the old surface is up to {np.max(E - L):.1f} m under the envelope, the "
          f"upper spline {np.min(S - E):.3f} m above it at least and {np.mean(S - E):.1f} m "
          "on average")
    return out


if __name__ == "__main__":
    main()
