"""The dense check and Eq. 1 on Gaussian hills, measured side by side with a reference revision.

    python experiments/bench_check.py                       # against daaa5e1 (numpy kernels)
    python experiments/bench_check.py --ref-rev <rev> --scenario 7001 --repeat 7

Two sections, both in one process, so that the ratios compare like with like on a shared
machine (CPU time beside wall time):

  check    ``trajopt.check(env, path)`` on the paths of one random scenario's mission
           (``plan_mission(random_scenario(seed), refine="nlp")``: every refinement attempt
           and every PSO path, the issue-12 workload), by this tree's ``trajopt`` and by the
           reference revision's (``git archive <rev> trajopt`` into a temporary folder,
           imported as ``trajopt_ref``); the verdicts must agree (feasible, n_samples,
           n_below_margin, n_out_of_bounds, n_uncertain).
  terrain  ``GaussianHills.height`` and ``slope_bound_near`` with 15 hills at N = 2000 and
           100 000 points, uniform over the workspace and along a random walk (a path's
           samples), by both trees.

Best of ``--repeat`` runs; nothing here is asserted by the tests.
"""

from __future__ import annotations

import argparse
import importlib
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def load_ref(rev: str, where: Path):
    """The reference revision's ``trajopt`` package, imported as ``trajopt_ref``."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "trajopt"],
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(where)], input=archive, check=True)
    (where / "trajopt").rename(where / "trajopt_ref")
    sys.path.insert(0, str(where))
    return importlib.import_module("trajopt_ref")


def best(f, repeat: int) -> tuple[float, float]:
    """(wall, CPU) seconds of the fastest of ``repeat`` calls (after one warm-up call)."""
    f()
    w = c = float("inf")
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        f()
        w, c = min(w, time.perf_counter() - t0), min(c, time.process_time() - c0)
    return w, c


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref-rev", default="daaa5e1", help="reference git revision")
    ap.add_argument("--scenario", type=int, default=7001, help="random scenario seed")
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args(argv)

    import swarm
    import trajopt
    from swarm.strategy.mission import plan_mission

    with tempfile.TemporaryDirectory() as tmp:
        ref = load_ref(args.ref_rev, Path(tmp))
        sc = swarm.random_scenario(args.scenario)
        env = sc.environment
        m = plan_mission(sc, seed=0, refine="nlp", tracking_margin=False, timing=False)
        paths = [r.path for leg in m.legs for _, r in leg.attempts] + [leg.pso.path
                                                                      for leg in m.legs]
        env_ref = ref.Environment.from_dict(env.to_dict())
        paths_ref = [ref.Path(p.start, p.end, p.waypoints, p.kind) for p in paths]

        print(f"check: {len(paths)} paths of random scenario {args.scenario} "
              f"({len(env.terrain.hills)} hills), best of {args.repeat}")
        keys = ("feasible", "n_samples", "n_below_margin", "n_out_of_bounds", "n_uncertain")
        new = [trajopt.check(env, p) for p in paths]
        old = [ref.check(env_ref, p) for p in paths_ref]
        same = sum(all(getattr(a, k) == getattr(b, k) for k in keys) for a, b in zip(new, old))
        print(f"  verdicts equal on {same}/{len(paths)} paths "
              f"({sum(r.feasible for r in new)} feasible)")
        wn, cn = best(lambda: [trajopt.check(env, p) for p in paths], args.repeat)
        wo, co = best(lambda: [ref.check(env_ref, p) for p in paths_ref], args.repeat)
        k = len(paths)
        print(f"  {'':10s} {'wall ms':>9s} {'CPU ms':>9s}  per check")
        print(f"  {args.ref_rev:10s} {wo / k * 1e3:9.2f} {co / k * 1e3:9.2f}")
        print(f"  {'this tree':10s} {wn / k * 1e3:9.2f} {cn / k * 1e3:9.2f}   "
              f"x{wo / wn:.1f} wall, x{co / cn:.1f} CPU")

        rng = np.random.default_rng(0)
        hills = tuple(trajopt.Hill(tuple(rng.uniform(10, 90, 2)), rng.uniform(20, 90),
                                   tuple(rng.uniform(1, 12, 2))) for _ in range(15))
        t_new = trajopt.GaussianHills(hills)
        t_ref = ref.GaussianHills(tuple(ref.Hill(h.center, h.height, h.spread) for h in hills))
        print("\nterrain: 15 hills, ms per call (wall), best of", args.repeat)
        print(f"  {'N':>7s} {'points':8s} {'method':17s} {args.ref_rev:>9s} {'this':>9s} "
              f"{'ratio':>6s}")
        for n in (2000, 100_000):
            walk = 50 + np.cumsum(rng.normal(0, 0.05, (n, 2)), axis=0)
            for name, (x, y) in (("uniform", rng.uniform(0, 100, (2, n))),
                                 ("walk", (walk[:, 0], walk[:, 1]))):
                rad = rng.uniform(0, 0.5, n)
                for meth in ("height", "slope_bound_near"):
                    arg = (x, y) if meth == "height" else (x, y, rad)
                    fn, fo = getattr(t_new, meth), getattr(t_ref, meth)
                    reps = args.repeat * (10 if n < 10_000 else 1)
                    a = best(lambda f=fo, a=arg: f(*a), reps)[0]
                    b = best(lambda f=fn, a=arg: f(*a), reps)[0]
                    print(f"  {n:7d} {name:8s} {meth:17s} {a * 1e3:9.3f} {b * 1e3:9.3f} "
                          f"{a / b:5.1f}x")

if __name__ == "__main__":
    main()
