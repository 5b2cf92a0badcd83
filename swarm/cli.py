"""The ``fireswarm`` command: plan missions, show and export scenarios, assess fires.

Errors in what the user gave (a bad scenario file, a bad option) are printed as one line on
stderr and exit with status 2; no traceback.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from collections.abc import Sequence
from pathlib import Path as FilePath

__all__ = ["main"]

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, status 2 (argparse's own convention)
        self.print_usage(sys.stderr)
        print(f"fireswarm: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def _build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="fireswarm",
        description="UAV-swarm forest-fire missions after Yan & Chen (2024): PSO paths over "
        "Gaussian-hill terrain, refined by CasADi/IPOPT or convex SCP; fire assessment and "
        "UAV allocation.",
        epilog="examples:\n  fireswarm mission                       the paper's mission -> "
        "./out\n  fireswarm mission --refine scp --seed 3 --out run3\n  fireswarm assess "
        "--uavs 30\n  fireswarm scenario export yan2024 --out mine.toml\n  fireswarm export "
        "out/mission.json --format plan --origin 46.25,7.10,900",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("-v", "--verbose", action="store_true", help="log what the library does")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    # -q/-v also after the sub-command (fireswarm mission -q); SUPPRESS keeps the global value
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                        help="print nothing but errors")
    common.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                        help="log what the library does")

    m = sub.add_parser("mission", parents=[common],
                       help="plan the whole strategy (Fig. 6) and write mission.json",
                       description="Plan start -> F1 -> ... -> Fn with PSO (and refinement), "
                       "assess every fire and allocate the fleet; write DIR/mission.json and "
                       "the paper's figures as PNG, and print a table.")
    m.add_argument("--scenario", default="yan2024",
                   help="built-in name or .toml/.json file (default: yan2024)")
    m.add_argument("--out", default="out", help="output folder (default: ./out)")
    m.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    m.add_argument("--refine", choices=("nlp", "scp", "none"), default="nlp",
                   help="refine the PSO seeds by CasADi/IPOPT (nlp), the convex SCP (scp) "
                   "or not at all (default: nlp)")
    m.add_argument("--uavs", type=int, default=None,
                   help="fleet size to allocate (default: the scenario's [fleet] size, 20)")
    m.add_argument("--order", choices=("given", "shortest"), default="given",
                   help="the locator's visiting order: the fires in file order (the paper's) "
                   "or the shortest open path over the planned legs (default: given)")
    m.add_argument("--no-dispatch", action="store_true",
                   help="skip the members' dispatch (timed, deconflicted flights)")
    m.add_argument("--jobs", type=int, default=-1,
                   help="joblib workers for the leg matrix and the dispatch (default: all "
                   "cores)")
    m.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run the parallel planning on a dask.distributed scheduler")
    m.add_argument("--preset", default=None,
                   help="PSO preset: paper, constriction or inertia (default: the scenario's)")
    m.add_argument("--no-figures", action="store_true", help="write mission.json only")

    s = sub.add_parser("scenario", parents=[common], help="show or export a scenario")
    ssub = s.add_subparsers(dest="action", metavar="ACTION", parser_class=_Parser)
    show = ssub.add_parser("show", parents=[common], help="print a scenario's summary")
    show.add_argument("spec", nargs="?", default="yan2024", help="built-in name or file")
    exp = ssub.add_parser("export", parents=[common],
                       help="write a scenario as TOML (or JSON)")
    exp.add_argument("spec", nargs="?", default="yan2024", help="built-in name or file")
    exp.add_argument("--out", default=None, help="file to write (default: stdout)")
    exp.add_argument("--format", choices=("toml", "json"), default=None,
                     help="default: from --out's suffix, else toml")
    ssub.add_parser("list", help="list the built-in scenarios")

    a = sub.add_parser("assess", parents=[common],
                       help="assess the fires and allocate the fleet (Table 3)",
                       description="Fire area A_f, severity S_f and F_contrl = A_f x S_f "
                       "(Eqs. 14-16) for every fire, the probability F_i / sum F (Eq. 12) and "
                       "the UAV counts by largest remainder and by the exact integer "
                       "programme.")
    a.add_argument("--scenario", default="yan2024", help="built-in name or file")
    a.add_argument("--uavs", type=int, default=20, help="fleet size (default: 20)")
    a.add_argument("--min-per-fire", type=int, default=0, help="UAVs every fire gets at least")
    a.add_argument("--json", action="store_true", help="print mission.json's fires list")

    x = sub.add_parser("export", parents=[common],
                       help="export a mission.json for a ground station",
                       description="Thin each leg's flown path (refined if clear, else PSO) "
                       "to waypoints within --tolerance, check the thinned route against the "
                       "terrain, and write QGC WPL 110, a QGroundControl .plan, GeoJSON or "
                       "CSV. Geodetic coordinates come from the scenario's [geo] origin (or "
                       "--origin) and scale.")
    x.add_argument("mission", help="a mission.json written by 'fireswarm mission'")
    x.add_argument("--format", choices=("qgc-wpl", "plan", "geojson", "csv"), default="qgc-wpl")
    x.add_argument("--out", default=None, help="file to write (default: next to the mission)")
    x.add_argument("--tolerance", type=float, default=0.25,
                   help="thinning tolerance in scenario units (default: 0.25)")
    x.add_argument("--origin", default=None, metavar="LAT,LON,ALT",
                   help="geodetic origin of the local (0, 0, 0) if the scenario has none")
    return p


# --------------------------------------------------------------------------------------------


def _say(args: argparse.Namespace, *lines: str) -> None:
    if not args.quiet:
        for line in lines:
            print(line)


def _fmt(v: float, nd: int = 2) -> str:
    return "-" if v is None else f"{v:.{nd}f}"


def _mission_table(mission) -> list[str]:
    refined = mission.refine != "none"
    head = ["leg", "length", "straight", "feasible", "min clear", "settled", "time ms"]
    if refined:
        head += [f"{mission.refine} length", "gap %", f"{mission.refine} feasible", "from",
                 f"{mission.refine} ms (all starts)"]
    rows = []
    for i, leg in enumerate(mission.legs):
        p = leg.pso
        row = [f"P{i + 1} {leg.source}->{leg.target}", _fmt(p.length), _fmt(leg.straight),
               "yes" if p.feasible else "NO", _fmt(p.report.min_clearance, 3),
               str(p.result.converged_at), _fmt(p.time_s * 1e3, 1)]
        if refined:
            r = leg.refined
            gap = 100.0 * (p.length - r.length) / p.length if p.length > 0 else 0.0
            row += [_fmt(r.length), _fmt(gap, 2), "yes" if r.report.feasible else "NO",
                    leg.refined_from, _fmt(sum(a.time_s for _, a in leg.attempts) * 1e3, 1)]
        if leg.trajectory is not None:
            row.append(_fmt(leg.trajectory.duration, 1))
        rows.append(row)
    if any(leg.trajectory is not None for leg in mission.legs):
        head.append("flight s")
    widths = [max(len(h), *(len(r[j]) for r in rows)) for j, h in enumerate(head)]
    line = lambda cells: "  ".join(c.rjust(w) if j else c.ljust(w)  # noqa: E731
                                   for j, (c, w) in enumerate(zip(cells, widths)))
    return [line(head), line(["-" * w for w in widths])] + [line(r) for r in rows]


def _cmd_mission(args: argparse.Namespace) -> int:
    from .mission import plan_mission
    from .scenario import load_scenario

    t0 = time.perf_counter()
    scenario = load_scenario(args.scenario)
    if args.uavs is not None and args.uavs < 1:
        raise ValueError(f"--uavs: need a whole number >= 1, got {args.uavs}")
    if args.seed < 0:
        raise ValueError(f"--seed: need a whole number >= 0, got {args.seed}")
    mission = plan_mission(scenario, seed=args.seed, preset=args.preset,
                           refine=None if args.refine == "none" else args.refine,
                           n_uavs=args.uavs, order=args.order,
                           dispatch=not args.no_dispatch, n_jobs=args.jobs, dask=args.dask)
    path = mission.save(args.out)
    written = []
    if not args.no_figures:
        import matplotlib

        matplotlib.use("Agg")
        from .figures import save_all

        written = save_all(mission, args.out)
        if mission.dispatch is not None:
            from .timeline import save_timeline

            written += save_timeline(mission, args.out)
    _say(args, f"fireswarm mission: {scenario.name}, seed {args.seed}, PSO preset "
               f"'{mission.preset}', refine {mission.refine}", "", *_mission_table(mission), "")
    if mission.table is not None:
        _say(args, mission.table.to_text(), "")
    if mission.order is not None and mission.order.how == "shortest":
        o = mission.order
        _say(args, f"order shortest ({o.solver}{', optimal' if o.optimal else ''}): "
                   f"{' -> '.join(['start', *o.names])}: {o.length:.2f} {scenario.units} "
                   f"against {o.given_length:.2f} in file order (saves {o.saving:.2f}, "
                   f"{100 * o.saving / o.given_length:.1f} %)", "")
    if mission.dispatch is not None:
        from .timeline import timeline_text

        _say(args, *timeline_text(mission), "")
    ok = "all legs clear" if mission.feasible else "SOME LEGS ARE NOT CLEAR"
    flight = (f"; flight {mission.duration:.1f} s" if any(leg.trajectory is not None
                                                        for leg in mission.legs) else "")
    _say(args, f"total length {mission.length:.2f} {scenario.units}{flight}; {ok}; planned in "
               f"{mission.time_s:.2f} s, {time.perf_counter() - t0:.2f} s with output",
         f"wrote {path}" + (f" and {len(written)} figures" if written else ""))
    if mission.dispatch is not None and mission.dispatch.conflicts:
        return 1  # written, but the separation is not kept: say so by the status
    return 0


def _cmd_scenario(args: argparse.Namespace) -> int:
    from .scenario import builtin_names, load_scenario

    if args.action in (None, "list"):
        _say(args, *builtin_names())
        return 0
    sc = load_scenario(args.spec)
    if args.action == "show":
        ws = sc.workspace
        lines = [f"scenario {sc.name} (units {sc.units}, scale {sc.scale} m/unit)",
                 f"workspace {list(ws.lower)} .. {list(ws.upper)}",
                 f"terrain   {sc.terrain.to_dict()['kind']}"]
        hills = getattr(sc.terrain, "hills", ())
        for i, h in enumerate(hills):
            lines.append(f"  M{i + 1}: center {list(h.center)}, height {h.height:g}, "
                         f"spread {list(h.spread)}")
        lines.append(f"start     {list(sc.start)}")
        for f in sc.fires:
            ground = float(sc.terrain.height(f.position[0], f.position[1]))
            hill = "" if f.hill is None else f", hill M{f.hill + 1}"
            lines.append(f"  {f.name}: {list(f.position)} ({f.position[2] - ground:.2f} above "
                         f"ground{hill})")
        lines.append(f"planner   {sc.planner.to_dict()}")
        _say(args, *lines)
        return 0
    fmt = args.format or ("json" if args.out and args.out.endswith(".json") else "toml")
    text = sc.to_json() + "\n" if fmt == "json" else sc.to_toml()
    if args.out:
        FilePath(args.out).write_text(text)
        _say(args, f"wrote {args.out}")
    else:
        sys.stdout.write(text)
    return 0


def _cmd_assess(args: argparse.Namespace) -> int:
    import json

    from .allocation import fire_table
    from .scenario import load_scenario

    sc = load_scenario(args.scenario)
    table = fire_table(sc, args.uavs, args.min_per_fire)
    if args.json:
        _say(args, json.dumps(table.to_dict(), indent=1))
    else:
        _say(args, f"fireswarm assess: {sc.name}, {args.uavs} UAVs", "", table.to_text())
    ok = table.proportional.success and table.milp.success
    return 0 if ok else 1


def _cmd_export(args: argparse.Namespace) -> int:
    import json

    from .export import SUFFIX, export_mission

    src = FilePath(args.mission)
    try:
        mission = json.loads(src.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{src.name}: not valid JSON: {e}") from None
    origin = None
    if args.origin:
        try:
            origin = tuple(float(v) for v in args.origin.split(","))
            assert len(origin) == 3
        except (ValueError, AssertionError):
            raise ValueError(f"--origin: need LAT,LON,ALT, got {args.origin!r}") from None
    text, route = export_mission(mission, args.format, args.tolerance, origin)
    out = FilePath(args.out) if args.out else src.with_suffix(SUFFIX[args.format])
    out.write_text(text)
    n = sum(len(leg.waypoints) - 1 for leg in route.legs)
    status = "clear" if route.feasible else "NOT CLEAR (see the legs' checks)"
    _say(args, f"wrote {out}: {n} waypoints after home over {len(route.legs)} legs; thinned "
               f"route {status}")
    return 0 if route.feasible else 1


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``fireswarm`` console script."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    handlers = {"mission": _cmd_mission, "scenario": _cmd_scenario, "assess": _cmd_assess,
                "export": _cmd_export}
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        return handlers[args.command](args)
    except BrokenPipeError:  # `fireswarm ... | head`: the reader left; not an error of ours
        sys.stderr.close()
        return 0
    except (ValueError, OSError, KeyError) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"fireswarm: error: {msg}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
