"""The ``fireswarm`` command: plan missions, show and export scenarios, assess fires.

Exit status: 0 success; 2 an error in what the user gave (a bad scenario file, a bad option:
one line on stderr, no traceback); 3 not safe: ``mission`` planned and wrote everything but
some leg is not clear or two UAVs come closer than the separation, or ``export``'s route is
not clear (nothing written unless ``--force``); 130 interrupted
(Ctrl-C: nothing of that run is written, earlier outputs are left as they were). See
``docs/architecture.md`` ("The command").
"""

from __future__ import annotations

import argparse
import logging
import sys
import textwrap
import time
import traceback
from collections.abc import Sequence
from pathlib import Path as FilePath

from trajopt.refinement.registry import METHODS

from .runtime.fileio import OutputError, OutputFolder, write_atomic
from .strategy.options import MissionOptions

__all__ = ["main", "EXIT_INTERNAL", "EXIT_USAGE", "EXIT_NOT_CLEAR", "EXIT_INTERRUPTED"]

#: An internal error (a bug of ours, never bad input): the traceback is shown.
EXIT_INTERNAL = 1
EXIT_USAGE = 2
#: ``fireswarm mission`` wrote its outputs, but at least one leg is not clear.
EXIT_NOT_CLEAR = 3
#: Interrupted by Ctrl-C (128 + SIGINT, the shell's convention).
EXIT_INTERRUPTED = 130

_EPILOG = """\
examples:
  fireswarm mission                       the paper's mission -> ./out
  fireswarm mission --refine scp --seed 3 --out run3
  fireswarm assess --uavs 30
  fireswarm scenario export yan2024 --out mine.toml
  fireswarm export out/mission.json --format plan --origin 46.25,7.10,900

the mission table (lengths in scenario units; 'scenario show' gives the unit):
  length     the PSO path's length        straight  the straight line start -> end
  feasible   the dense check's verdict    min clear lowest height above the terrain
  settled    PSO iteration at which the best stopped improving
  saved %    (PSO length - refined length) / PSO length: what refinement took off
  from       where the kept refinement started: pso = the PSO's best path, pso#k = the
             swarm's k-th other distinct personal best, line+0.10 = the straight line
             lifted over the terrain and bowed 0.10 x the leg's horizontal length to the
             left (line-0.10: to the right; line+0.00: straight)
  (the docs' "gap" is another number: a length above the best known for the leg)

exit status: 0 done; 1 internal error (a bug: traceback on stderr); 2 bad input (one line
on stderr); 3 not safe: mission written but a leg not clear or a separation conflict, or
export's route not clear (nothing written); 130 interrupted (nothing written).
docs: docs/architecture.md, docs/scenario-format.md, docs/mission-json.md"""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, status 2 (argparse's own convention)
        self.print_usage(sys.stderr)
        print(f"fireswarm: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def _version() -> str:
    """``fireswarm X.Y.Z (Python A.B.C)``: the installed distribution's version."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        v = version("fireswarm")
    except PackageNotFoundError:  # run from a source tree that was never installed
        v = "(not installed: pip install -e .)"
    return f"fireswarm {v} (Python {sys.version.split()[0]})"


def _build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="fireswarm",
        description="UAV-swarm forest-fire missions after Yan & Chen (2024): PSO paths over "
        "Gaussian-hill terrain, refined by CasADi/IPOPT or convex SCP; fire assessment and "
        "UAV allocation.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=_version(),
                   help="print fireswarm's version and exit")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("-v", "--verbose", action="store_true",
                   help="progress per leg and the library's log on stderr")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    # -q/-v also after the sub-command (fireswarm mission -q); SUPPRESS keeps the global value
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                        help="print nothing but errors")
    common.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                        help="progress per leg and the library's log on stderr")
    # the fleet to allocate, shared by `mission` and `assess`
    alloc = argparse.ArgumentParser(add_help=False)
    alloc.add_argument("--uavs", type=int, default=None,
                       help="fleet size to allocate (default: the scenario's [fleet] size, 20)")
    alloc.add_argument("--min-per-fire", type=int, default=MissionOptions.min_per_fire,
                       metavar="M",
                       help="UAVs every fire gets at least (default: 0, so a small fire may "
                       "get none)")

    m = sub.add_parser("mission", parents=[common, alloc],
                       help="plan the whole strategy (Fig. 6) and write mission.json",
                       description=textwrap.fill(
                           "Assess every fire and allocate the fleet, then plan start -> F1 -> "
                           "... -> Fn with PSO (and refinement); write DIR/mission.json and "
                           "the paper's figures as PNG, and print a table. Progress per leg "
                           "goes to stderr when it is a terminal (or with -v). Exit status 3 "
                           "when a leg is not clear; 130 when interrupted (nothing is "
                           "written).", 88),
                       epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    m.add_argument("--scenario", default="yan2024",
                   help="built-in name or .toml/.json file (default: yan2024)")
    m.add_argument("--out", default="out", help="output folder (default: ./out)")
    m.add_argument("--seed", type=int, default=MissionOptions.seed,
                   help=f"random seed (default: {MissionOptions.seed})")
    m.add_argument("--refine", choices=(*METHODS, "none"), default="nlp",
                   help="refine the PSO seeds by CasADi/IPOPT (nlp), the convex SCP (scp) "
                   "or not at all (default: nlp)")
    m.add_argument("--refine-option", dest="refine_option", action="append", default=[],
                   metavar="KEY=VALUE",
                   help="an option of the --refine method (repeatable; VALUE a TOML value, "
                   "KEY.SUB for a solver table: max_iter=100, ipopt.mu_strategy=adaptive; "
                   "docs/model.md)")
    m.add_argument("--order", choices=("given", "shortest"), default=MissionOptions.order,
                   help="the locator's visiting order: the fires in file order (the paper's) "
                   "or the shortest open path over the planned legs (default: given)")
    m.add_argument("--no-dispatch", action="store_true",
                   help="skip the members' dispatch (timed, deconflicted flights)")
    m.add_argument("--jobs", type=int, default=MissionOptions.n_jobs,
                   help="joblib workers for the leg matrix and the dispatch, at most the "
                   "cores (default: -1, all cores)")
    m.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run the parallel planning on a dask.distributed scheduler at "
                   "tcp://HOST:PORT (probed within 5 s before any planning)")
    m.add_argument("--preset", default=None,
                   help="PSO preset: paper, constriction or inertia (default: the scenario's)")
    m.add_argument("--no-figures", action="store_true", help="write mission.json only")
    m.add_argument("--format", dest="fig_format", choices=("png", "pdf", "svg"), default="png",
                   help="figure file format (default: png)")
    m.add_argument("--dpi", type=float, default=150,
                   help="figure resolution in dots per inch, 10 to 1200 (default: 150)")
    m.add_argument("--view", action="store_true",
                   help="also write DIR/mission.html: the interactive 3-D view (and map)")

    s = sub.add_parser("scenario", parents=[common], help="show or export a scenario")
    ssub = s.add_subparsers(dest="action", metavar="ACTION", parser_class=_Parser)
    show = ssub.add_parser("show", parents=[common], help="print a scenario's summary")
    show.add_argument("spec", nargs="?", default="yan2024",
                      help="built-in name or file (default: yan2024)")
    exp = ssub.add_parser("export", parents=[common],
                       help="write a scenario as TOML (or JSON)")
    exp.add_argument("spec", nargs="?", default="yan2024",
                     help="built-in name or file (default: yan2024)")
    exp.add_argument("--out", default=None, help="file to write (default: stdout)")
    exp.add_argument("--format", choices=("toml", "json"), default=None,
                     help="default: from --out's suffix, else toml")
    ssub.add_parser("list", help="list the built-in scenarios")

    a = sub.add_parser("assess", parents=[common, alloc],
                       help="assess the fires and allocate the fleet (Table 3)",
                       description="Fire area A_f, severity S_f and F_contrl = A_f x S_f "
                       "(Eqs. 14-16) for every fire, the probability F_i / sum F (Eq. 12) and "
                       "the UAV counts by largest remainder and by the exact integer "
                       "programme.")
    a.add_argument("--scenario", default="yan2024",
                   help="built-in name or .toml/.json file (default: yan2024)")
    a.add_argument("--json", action="store_true", help="print mission.json's fires list")

    x = sub.add_parser("export", parents=[common],
                       help="export a mission.json for a ground station / autopilot",
                       description="Read a mission.json (validated), take each leg's flown "
                       "path (refined if it is clear by a fresh check against the terrain, "
                       "else PSO), thin it to waypoints whose straight segments keep the "
                       "clearance margin (RDP, then repair), and write a mission: take-off, "
                       "speed changes, waypoints, optional loiter at each fire, then return "
                       "or land, as QGC WPL 110, a QGroundControl .plan, GeoJSON or CSV. "
                       "Exit status: 0 written and clear; 2 bad input; 3 the route is not "
                       "clear (nothing written unless --force). See docs/exports.md.")
    x.add_argument("mission", help="a mission.json written by 'fireswarm mission'")
    x.add_argument("--format", choices=("qgc-wpl", "plan", "geojson", "csv"), default="qgc-wpl",
                   help="default: qgc-wpl")
    x.add_argument("--out", default=None,
                   help="file to write (default: next to the mission, by format)")
    x.add_argument("--tolerance", type=float, default=0.25,
                   help="thinning (RDP) tolerance in scenario units (default: 0.25)")
    x.add_argument("--origin", default=None, metavar="LAT,LON,ALT",
                   help="geodetic origin of the local (0, 0, 0) if the scenario has none")
    x.add_argument("--end", choices=("rtl", "land", "none"), default="rtl",
                   help="after the last fire: climb to a terrain-clear return altitude and "
                   "return to launch, land there, or stop (default: rtl)")
    x.add_argument("--loiter", type=float, default=0.0, metavar="SECONDS",
                   help="loiter this long at each fire (MAV_CMD_NAV_LOITER_TIME; default 0: "
                   "fly on)")
    x.add_argument("--accept-radius", type=float, default=None, metavar="M",
                   help="waypoint acceptance radius in metres; closer waypoints are merged "
                   "(default: 2 m, a fixed wing's min_turn_radius if larger)")
    x.add_argument("--firmware", choices=("px4", "ardupilot", "generic"), default="px4",
                   help=".plan firmwareType, and whose parameters the .params file beside a "
                   "qgc-wpl or plan mission sets (battery failsafe, fence; none for generic; "
                   "default: px4)")
    x.add_argument("--alt-frame", choices=("relative", "amsl", "terrain"), default="relative",
                   help="altitude frame of the items: above home (MAV_FRAME 3), above mean "
                   "sea level (0), or above the DEM (10, ArduPilot only; default: relative)")
    x.add_argument("--max-items", type=int, default=None, metavar="N",
                   help="most mission items a route may have: thinned further to fit, else "
                   "refused (--all-uavs: split into parts that chain; default: 250)")
    x.add_argument("--battery-volts", type=float, default=None, metavar="V",
                   help="nominal pack voltage for ArduPilot's mAh thresholds (default: 22.2, "
                   "a 6S pack)")
    x.add_argument("--all-uavs", default=None, metavar="DIR",
                   help="write one file per UAV of the mission's dispatch (and the locator) "
                   "into DIR, plus DIR/fleet.json")
    x.add_argument("--cycle", type=int, default=None, metavar="K",
                   help="with --all-uavs on a fireswarm monitor mission: the flights of "
                   "replanning cycle K only (mission.json cycles[K], 0 = the first; default: "
                   "the whole horizon, each UAV's route split by cycle to fit --max-items)")
    x.add_argument("--force", action="store_true",
                   help="write the files even if the route is NOT clear (exit status stays 3)")

    mo = sub.add_parser("monitor", parents=[common],
                        help="replan a swarm over spreading fires and write mission.json",
                        description=textwrap.fill(
                            "Spread the scenario's fires ([spread]) over its horizon; every "
                            "replan interval advance the engine, assimilate what the UAVs "
                            "observed of a perturbed 'truth' fire, re-assess every fire, "
                            "re-allocate the members with a switching cost and fly them to "
                            "stations along the forecast perimeter. Write DIR/mission.json "
                            "(schema 3, with cycles) and the figures; print a table per "
                            "cycle and the twin experiment's metrics. Exit status 3 when two "
                            "UAVs come closer than the separation or a flight is not clear; "
                            "130 when interrupted (nothing is written).", 88),
                        epilog="docs: docs/monitor.md, docs/mission-json.md",
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    mo.add_argument("scenario", nargs="?", default="jacksboro-spread",
                    help="built-in name or .toml/.json file with a [spread] table (default: "
                    "jacksboro-spread)")
    mo.add_argument("--out", default="out", help="output folder (default: ./out)")
    mo.add_argument("--seed", type=int, default=0,
                    help="random seed of the plans and of the truth's perturbation (default: 0)")
    mo.add_argument("--uavs", type=int, default=None,
                    help="member UAVs (default: the scenario's [fleet] size)")
    mo.add_argument("--switch-cost", type=float, default=1.0, metavar="C",
                    help="what leaving its fire costs a member, in UAVs of the allocation's "
                    "deviation from Eq. 12's shares (default: 1.0)")
    mo.add_argument("--static", action="store_true",
                    help="the baseline: dispatch once, never replan")
    mo.add_argument("--no-assimilation", action="store_true",
                    help="never restart the forecast from the observations")
    mo.add_argument("--no-rotation", action="store_true",
                    help="no battery rotation: members go back to their pads when the "
                    "reserve calls them and stay down (docs/monitor.md)")
    mo.add_argument("--horizon", type=float, default=None, metavar="S",
                    help="seconds to monitor (default: the scenario's [spread] horizon)")
    mo.add_argument("--no-figures", action="store_true", help="write mission.json only")
    mo.add_argument("--dpi", type=float, default=150,
                    help="figure resolution in dots per inch, 10 to 1200 (default: 150)")

    w = sub.add_parser("view", parents=[common],
                       help="write an interactive HTML view of a mission.json",
                       description="One self-contained HTML file (plotly, its JavaScript "
                       "inlined: opens offline): the terrain, fires sized by F_contrl, start "
                       "and bases, every leg's PSO and refined paths (click the legend to "
                       "hide), the UAVs animated over mission time when the mission is timed, "
                       "and for a georeferenced mission a lat/lon map over the DEM's "
                       "hillshade.")
    w.add_argument("mission", help="a mission.json written by 'fireswarm mission'")
    w.add_argument("--out", default=None, help="HTML file (default: beside the mission)")
    w.add_argument("--tiles", default=None, metavar="URL",
                   help="offer web tiles under the map, e.g. "
                   "https://tile.openstreetmap.org/{z}/{x}/{y}.png (behind a button: fetched "
                   "only when pressed, shown only online)")
    w.add_argument("--exaggeration", type=float, default=None,
                   help="vertical exaggeration of the 3-D scene, in (0, 1000] (default: 1 on "
                   "analytic terrain, a stated round number on a DEM)")
    return p


# --------------------------------------------------------------------------------------------


def _say(args: argparse.Namespace, *lines: str) -> None:
    if not args.quiet:
        for line in lines:
            print(line)
        sys.stdout.flush()  # in order with the progress on stderr, also through a pipe


def _fmt(v: float, nd: int = 2) -> str:
    return "-" if v is None else f"{v:.{nd}f}"


def _mission_table(mission) -> list[str]:
    refined = mission.refine != "none"
    head = ["leg", "length", "straight", "feasible", "min clear", "settled", "time ms"]
    if refined:
        head += [f"{mission.refine} length", "saved %", f"{mission.refine} feasible", "from",
                 f"{mission.refine} ms (all starts)"]
    rows = []
    for i, leg in enumerate(mission.legs):
        p = leg.pso
        row = [f"P{i + 1} {leg.source}->{leg.target}", _fmt(p.length), _fmt(leg.straight),
               "yes" if p.feasible else "NO", _fmt(p.report.min_clearance, 3),
               str(p.result.converged_at), _fmt(p.time_s * 1e3, 1)]
        if refined:
            r = leg.refined
            saved = 100.0 * (p.length - r.length) / p.length if p.length > 0 else 0.0
            row += [_fmt(r.length), _fmt(saved, 2), "yes" if r.report.feasible else "NO",
                    leg.refined_from, _fmt(leg.refine_seconds * 1e3, 1)]
        if leg.trajectory is not None:
            row.append(_fmt(leg.trajectory.duration, 1))
        rows.append(row)
    if any(leg.trajectory is not None for leg in mission.legs):
        head.append("flight s")
    widths = [max(len(h), *(len(r[j]) for r in rows)) for j, h in enumerate(head)]
    line = lambda cells: "  ".join(c.rjust(w) if j else c.ljust(w)  # noqa: E731
                                   for j, (c, w) in enumerate(zip(cells, widths)))
    return [line(head), line(["-" * w for w in widths])] + [line(r) for r in rows]


def _progress(args: argparse.Namespace):
    """The per-leg progress printer: on stderr when it is a terminal or with -v; never -q."""
    if args.quiet or not (args.verbose or sys.stderr.isatty()):
        return None

    def show(message: str) -> None:
        print(f"fireswarm: {message}", file=sys.stderr, flush=True)

    return show


class UsageError(ValueError):
    """A bad option of the command (the one-line message names it and the value)."""


def _mission_owns(name: str) -> bool:
    """The files a ``fireswarm mission`` run writes into ``--out``: mission.json, mission.html
    and the figures in any format (a run removes those of an earlier run it did not write)."""
    from .show.figures import FIGURE_NAMES, FORMATS

    stem, _, ext = name.rpartition(".")
    return name in ("mission.json", "mission.html") or (stem in FIGURE_NAMES
                                                        and ext in FORMATS)


def _fleet_owns(name: str) -> bool:
    """The files ``fireswarm export --all-uavs DIR`` writes: fleet.json, one route file per
    UAV (locator, uavNN; one cycle's: uavNN.cycleKK) in any export format, or its numbered
    parts, and its .params."""
    import re

    from .exports.export import SUFFIX

    exts = "|".join(re.escape(x) for x in SUFFIX.values())
    return name == "fleet.json" or re.fullmatch(
        rf"(locator|uav\d+)(\.cycle\d+)?((\.part\d+)?({exts})|\.params)", name) is not None


def _check_jobs(args: argparse.Namespace) -> None:
    """``--jobs``: -1 (every core) or a whole number >= 1, capped at the cores (said on
    stderr): more workers than cores only multiply the memory."""
    from .runtime.parallel import n_workers

    if args.jobs == 0 or args.jobs < -1:
        raise UsageError(f"--jobs: need -1 (all cores) or a whole number >= 1, got {args.jobs}")
    cores = n_workers(-1)
    if args.jobs > cores:
        print(f"fireswarm: --jobs {args.jobs}: this machine has {cores} cores; using {cores} "
              "workers", file=sys.stderr)
        args.jobs = cores


def _allocation_scenario(args: argparse.Namespace):
    """The options ``mission`` and ``assess`` share (``--uavs``, ``--min-per-fire``) checked,
    the scenario loaded, ``--uavs`` defaulted to its ``[fleet] size``: the scenario."""
    from .scenarios.scenario import load_scenario
    from .strategy.preflight import LIMITS

    if args.uavs is not None and not 1 <= args.uavs <= LIMITS["uavs"]:
        raise UsageError(f"--uavs: need a whole number in 1..{LIMITS['uavs']}, got {args.uavs}")
    if args.min_per_fire < 0:
        raise UsageError(f"--min-per-fire: need a whole number >= 0, got {args.min_per_fire}")
    scenario = load_scenario(args.scenario)
    if args.uavs is None:
        args.uavs = scenario.fleet.size
    n = len(scenario.fires)
    if args.min_per_fire * n > args.uavs:
        raise UsageError(f"--min-per-fire: {n} fires x {args.min_per_fire} = "
                         f"{n * args.min_per_fire} UAVs, more than --uavs {args.uavs}")
    return scenario


def _refine_options(args: argparse.Namespace) -> dict | None:
    """``--refine-option KEY=VALUE`` as the method's options dict (``KEY.SUB=VALUE`` into the
    table ``KEY``; VALUE read as TOML, else as a string); checked by the method's options class
    (:func:`trajopt.refinement.registry.refiner_options`)."""
    import tomllib

    if not args.refine_option:
        return None
    if args.refine == "none":
        raise UsageError("--refine-option: given with --refine none; drop it or choose a method")
    out: dict = {}
    for item in args.refine_option:
        key, eq, text = item.partition("=")
        if not eq or not key.strip():
            raise UsageError(f"--refine-option: need KEY=VALUE, got {item!r}")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text
        head, dot, sub = key.strip().partition(".")
        if dot:
            out.setdefault(head, {})[sub] = value
        else:
            out[head] = value
    return out


def _cmd_mission(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    if args.seed < 0:
        raise UsageError(f"--seed: need a whole number >= 0, got {args.seed}")
    _check_jobs(args)
    if args.dask is not None:
        if args.no_dispatch and args.order == "given":
            raise UsageError("--dask: with --no-dispatch and --order given nothing runs on a "
                             "scheduler (it runs the dispatch and the --order shortest leg "
                             "matrix); drop --dask")
        from .runtime.parallel import check_scheduler

        args.dask = check_scheduler(args.dask)  # a scheduler that answers, within 5 s
    scenario = _allocation_scenario(args)
    n = len(scenario.fires)
    if not args.no_figures:
        from .show.figures import check_figure_options

        check_figure_options(args.dpi, args.fig_format, args.uavs + 1)
    from .optimisers.pso import PRESETS
    from .strategy.mission import plan_mission
    from .strategy.preflight import check_mission

    if args.preset is not None and args.preset not in PRESETS:
        raise UsageError(f"--preset: unknown preset {args.preset!r} (choose from "
                         f"{', '.join(PRESETS)})")
    options = MissionOptions(seed=args.seed, preset=args.preset, refine=args.refine,
                             refine_options=_refine_options(args), n_uavs=args.uavs,
                             min_per_fire=args.min_per_fire, order=args.order,
                             dispatch=not args.no_dispatch, n_jobs=args.jobs, dask=args.dask)
    # what the mission will need, against the limits, before the output folder is made
    spec = FilePath(args.scenario)
    check_mission(scenario, args.uavs, not args.no_dispatch, args.order,
                  source=spec.name if spec.is_file() else None)

    with OutputFolder(args.out, "--out", _mission_owns) as folder:
        stage = folder.stage
        preset = args.preset or scenario.planner.preset
        _say(args, f"fireswarm mission: {scenario.name}, seed {args.seed}, PSO preset "
                   f"'{preset}', refine {args.refine}, {n} fires, {args.uavs} UAVs")
        mission = plan_mission(scenario, options, progress=_progress(args))
        mission.save(stage)
        n_fig = 0
        if not args.no_figures:
            import matplotlib

            matplotlib.use("Agg")
            from .show.figures import save_all

            n_fig = len(save_all(mission, stage, dpi=args.dpi, fmt=args.fig_format))
            if mission.dispatch is not None:
                from .show.timeline import save_timeline

                n_fig += len(save_timeline(mission, stage, dpi=args.dpi, fmt=args.fig_format))
        if args.view:
            from .show.view import write_view

            write_view(stage / "mission.json")
            n_fig += 1
        folder.publish(last="mission.json")
    path = FilePath(args.out) / "mission.json"
    _say(args, "", f"lengths in {scenario.length_unit}", *_mission_table(mission), "")
    if mission.table is not None:
        _say(args, mission.table.to_text(), "")
        idle = [r["name"] for r in mission.table.rows() if r["proportional"] == 0]
        if idle:
            _say(args, f"note: {', '.join(idle)} get{'s' if len(idle) == 1 else ''} no UAV "
                       "(--min-per-fire 1 gives every fire one)", "")
    if mission.order is not None and mission.order.how == "shortest":
        o = mission.order
        _say(args, f"order shortest ({o.solver}{', optimal' if o.optimal else ''}): "
                   f"{' -> '.join(['start', *o.names])}: {o.length:.2f} {scenario.length_unit} "
                   f"against {o.given_length:.2f} in file order (saves {o.saving:.2f}, "
                   f"{100 * o.saving / o.given_length:.1f} %)", "")
    if mission.dispatch is not None:
        from .show.timeline import timeline_text

        _say(args, *timeline_text(mission), "")
    elif not args.no_dispatch and scenario.vehicle.fixed_wing:
        from .planning.legs import DISPATCH_NEEDS_HOVER

        _say(args, f"note: no dispatch: {DISPATCH_NEEDS_HOVER}", "")
    ok = "all legs clear" if mission.feasible else "SOME LEGS ARE NOT CLEAR"
    total = f"{mission.length:.2f} {scenario.length_unit}"
    if scenario.length_unit != "m":
        total += f" = {scenario.to_metres(mission.length):.1f} m"
    timed = any(leg.trajectory is not None for leg in mission.legs)
    flight = f"; last fire reached at {mission.duration:.1f} s" if timed else ""
    _say(args, f"total length {total}{flight}; {ok}; planned in "
               f"{mission.time_s:.2f} s, {time.perf_counter() - t0:.2f} s with output",
         f"wrote {path}" + (f" and {n_fig} files beside it" if n_fig else ""))
    if not mission.feasible:
        from .planning.legs import flown_clear

        bad = [f"{leg.source}->{leg.target}" for leg in mission.legs if not flown_clear(leg)]
        print(f"fireswarm: not clear: {', '.join(bad)} (exit status {EXIT_NOT_CLEAR})",
              file=sys.stderr)
        return EXIT_NOT_CLEAR
    if mission.dispatch is not None and mission.dispatch.conflicts:
        print(f"fireswarm: {mission.dispatch.conflicts} separation conflicts (see the "
              f"timeline above; exit status {EXIT_NOT_CLEAR})", file=sys.stderr)
        return EXIT_NOT_CLEAR
    return 0


def _monitor_owns(name: str) -> bool:
    """The files ``fireswarm monitor`` writes into ``--out``."""
    from .show.monitor_figures import MONITOR_FIGURES

    return name == "mission.json" or name in {f"{n}.png" for n in MONITOR_FIGURES}


def _cmd_monitor(args: argparse.Namespace) -> int:
    from .scenarios.scenario import Scenario, load_scenario
    from .strategy.preflight import LIMITS

    t0 = time.perf_counter()
    if args.seed < 0:
        raise UsageError(f"--seed: need a whole number >= 0, got {args.seed}")
    if args.uavs is not None and not 1 <= args.uavs <= LIMITS["uavs"]:
        raise UsageError(f"--uavs: need a whole number in 1..{LIMITS['uavs']}, got {args.uavs}")
    if not (args.switch_cost >= 0 and args.switch_cost < float("inf")):
        raise UsageError(f"--switch-cost: need a number >= 0, got {args.switch_cost}")
    if not 10 <= args.dpi <= 1200:
        raise UsageError(f"--dpi: need a number in 10..1200, got {args.dpi:g}")
    scenario = load_scenario(args.scenario)
    if scenario.spread is None:
        raise UsageError(f"scenario: {scenario.name!r} has no [spread] table: nothing spreads "
                         "(give one, docs/monitor.md, or try jacksboro-spread)")
    if args.horizon is not None:
        if not args.horizon > 0:
            raise UsageError(f"--horizon: need a number of seconds > 0, got {args.horizon:g}")
        d = scenario.to_dict()
        d["spread"]["horizon"] = float(args.horizon)
        d["spread"]["replan_interval"] = min(d["spread"]["replan_interval"], args.horizon)
        scenario = Scenario.from_dict(d, scenario.name)
    from .spread import ENGINES, engine_available

    if not engine_available(scenario.spread.engine):
        eng = scenario.spread.engine
        raise UsageError(f"spread.engine: {eng!r} is not installed in the release fireswarm "
                         f"drives; pip install 'fireswarm[{ENGINES[eng]}]'")
    from .strategy.monitor import run_monitor

    n = args.uavs or scenario.fleet.size
    with OutputFolder(args.out, "--out", _monitor_owns) as folder:
        sp = scenario.spread
        _say(args, f"fireswarm monitor: {scenario.name}, seed {args.seed}, {sp.engine}, "
                   f"{len(scenario.fires)} fires, {n} UAVs, {sp.horizon:g} s every "
                   f"{sp.replan_interval:g} s" + (" (static plan)" if args.static else ""))
        res = run_monitor(scenario, args.seed, n, mode="static" if args.static else "replan",
                          switch_cost=args.switch_cost, assimilate=not args.no_assimilation,
                          rotation=not args.no_rotation, progress=_progress(args))
        res.save(folder.stage)
        n_fig = 0
        if not args.no_figures:
            import matplotlib

            matplotlib.use("Agg")
            from .show.monitor_figures import save_monitor_figures

            n_fig = len(save_monitor_figures(res, folder.stage, dpi=args.dpi))
        folder.publish(last="mission.json")
    _say(args, "", *_monitor_table(res), "")
    m = res.metrics
    ja = m["jaccard"]
    _say(args, f"observed fraction of the truth perimeter (time-averaged): "
               f"{m['observed_fraction']:.3f}; longest unobserved stretch of the front: "
               f"{m['longest_gap_s']:.0f} s",
         "forecast Jaccard of the burnt area, with / without assimilation: "
         + ", ".join(f"+{int(k) // 60} min {v['with']:.3f} / {v['without']:.3f}"
                     for k, v in ja.items()),
         f"{res.separation.summary()}; clearance: {res.clearance['flights']} flights, "
         + ("all clear" if res.clearance["ok"] else
            f"NOT CLEAR: {', '.join(res.clearance['not_clear'])}"),
         *_battery_line(m.get("battery")),
         f"cycle time median {m['cycle_time_s']['median']:.2f} s, max "
         f"{m['cycle_time_s']['max']:.2f} s; {time.perf_counter() - t0:.1f} s in all",
         f"wrote {FilePath(args.out) / 'mission.json'}"
         + (f" and {n_fig} figures beside it" if n_fig else ""))
    if res.separation.conflicts or not res.clearance["ok"]:
        print(f"fireswarm: not safe: {res.separation.conflicts} separation conflicts, "
              f"{len(res.clearance['not_clear'])} flights not clear (exit status "
              f"{EXIT_NOT_CLEAR})", file=sys.stderr)
        return EXIT_NOT_CLEAR
    return 0


def _battery_line(b) -> list[str]:
    """The battery rotation's line of ``fireswarm monitor`` (none for the static plan)."""
    if not b:
        return []

    def f(x, fmt):
        return "-" if x is None else format(x, fmt)

    return [f"batteries: rotation {'on' if b['rotation'] else 'off'}, {b['spares']} spares, "
            f"{b['returns']} flights back, {b['relieved']} relieved (hand-over gap median "
            f"{f(b['gap_median_s'], '.1f')} s, max {f(b['gap_max_s'], '.1f')} s); lowest "
            f"battery on landing {f(b['lowest_landing'], '.3f')} (reserve {b['reserve']:g})"]


def _monitor_table(res) -> list[str]:
    """One line per cycle: time, each fire's A_f (ha), S_f and UAVs, the flights."""
    lines = [f"{'t (min)':>7}  {'fire':<6} {'A_f (ha)':>9} {'S_f':>6} {'UAVs':>5} "
             f"{'stations':>8}  flights"]
    for c in res.cycles:
        rows = c["assessments"] or [None]
        for i, a in enumerate(rows):
            t = f"{c['time'] / 60:7.0f}" if i == 0 else " " * 7
            fl = str(len(c["flights"])) if i == 0 else ""
            if a is None:
                lines.append(f"{t}  {'-':<6} {'-':>9} {'-':>6} {'-':>5} {'-':>8}  {fl}")
                continue
            al = c["allocation"].get(a["fire"], {})
            lines.append(f"{t}  {a['fire']:<6} {a['area'] / 1e4:9.2f} {a['severity']:6.1f} "
                         f"{al.get('uavs', 0):5d} {al.get('stations', '-')!s:>8}  {fl}")
    return lines


def _cmd_view(args: argparse.Namespace) -> int:
    from .show.view import check_exaggeration, write_view

    check_exaggeration(args.exaggeration)
    src = FilePath(args.mission)
    if not src.exists():
        raise UsageError(f"mission: no such file {args.mission!r}")
    out = write_view(src, args.out, tiles=args.tiles, exaggeration=args.exaggeration)
    _say(args, f"wrote {out}")
    return 0


def _cmd_scenario(args: argparse.Namespace) -> int:
    from .scenarios.scenario import builtin_names, load_scenario

    if args.action in (None, "list"):
        _say(args, *builtin_names())
        return 0
    sc = load_scenario(args.spec)
    if args.action == "show":
        ws = sc.workspace
        lines = [f"scenario {sc.name} (lengths in {sc.length_unit})",
                 f"workspace {list(ws.lower)} .. {list(ws.upper)}",
                 f"terrain   {sc.terrain.to_dict()['kind']}"]
        hills = getattr(sc.terrain, "hills", ())
        for i, h in enumerate(hills):
            lines.append(f"  M{i + 1}: center {list(h.center)}, height {h.height:g}, "
                         f"spread {list(h.spread)}")
        lines.append(f"start     {list(sc.start)}")
        for f in sc.fires:
            # the ground (on a DEM the bilinear reading of its posts, not the planning surface)
            from trajopt.terrains.terrain import terrain_ground

            ground = float(terrain_ground(sc.terrain, f.position[0], f.position[1]))
            hill = "" if f.hill is None else f", hill M{f.hill + 1}"
            lines.append(f"  {f.name}: {list(f.position)} ({f.position[2] - ground:.2f} above "
                         f"ground{hill})")
        lines.append(f"planner   {sc.planner.to_dict()}")
        _say(args, *lines)
        return 0
    fmt = args.format or ("json" if args.out and args.out.endswith(".json") else "toml")
    text = sc.to_json() + "\n" if fmt == "json" else sc.to_toml()
    if args.out:
        src = FilePath(args.spec)
        write_atomic(args.out, text, "--out", [src] if src.is_file() else [], "input scenario")
        _say(args, f"wrote {args.out}")
    else:
        sys.stdout.write(text)
    return 0


def _cmd_assess(args: argparse.Namespace) -> int:
    import json

    from .fires.allocation import fire_table

    sc = _allocation_scenario(args)
    table = fire_table(sc, args.uavs, args.min_per_fire)
    if args.json:
        _say(args, json.dumps(table.to_dict(), indent=1))
    else:
        _say(args, f"fireswarm assess: {sc.name}, {args.uavs} UAVs", "", table.to_text())
    for alloc in (table.proportional, table.milp):
        if not alloc.success:
            raise UsageError(f"{alloc.method} allocation: {alloc.message}")
    return 0




def _cmd_export(args: argparse.Namespace) -> int:
    from .exports.export import (
        BATTERY_VOLTS,
        MAX_ITEMS,
        MISSION_FORMATS,
        SUFFIX,
        ExportOptions,
        export_fleet,
        mission_route,
        params_file,
        render,
    )
    from .runtime.fileio import check_target, same_file
    from .strategy.missionfile import read_mission_file

    src = FilePath(args.mission)
    if not src.exists():
        raise UsageError(f"mission: no such file {args.mission!r}")
    opts = ExportOptions(tolerance=args.tolerance, end=args.end, loiter=args.loiter,
                         accept_radius=args.accept_radius, firmware=args.firmware,
                         force=args.force, alt_frame=args.alt_frame,
                         max_items=MAX_ITEMS if args.max_items is None else args.max_items,
                         battery_volts=(BATTERY_VOLTS if args.battery_volts is None
                                        else args.battery_volts))
    if args.cycle is not None and not args.all_uavs:
        raise UsageError(f"--cycle: exports the flights of one cycle for the whole fleet; "
                         f"give --all-uavs DIR with it, got --cycle {args.cycle}")
    if args.all_uavs:
        out_dir = FilePath(args.all_uavs)
        if out_dir.exists() and not out_dir.is_dir():
            raise UsageError(f"--all-uavs: {args.all_uavs!r} exists and is not a folder")
    else:  # the file to write, checked before the mission is read and its route built
        out = check_target(args.out if args.out else src.with_suffix(SUFFIX[args.format]),
                           "--out", [src], "input mission")
    mission = read_mission_file(src)
    if args.all_uavs:
        files, routes = export_fleet(mission, args.format, opts, args.origin, str(src),
                                     src.parent, args.cycle)
        if any(same_file(out_dir / name, src) for name in files):
            raise UsageError(f"--all-uavs: would overwrite the input mission {str(src)!r}")
    else:
        route = mission_route(mission, opts, args.origin, src.name, src.parent)
        routes = [route]
        files = {out.name: render(route, args.format)}
        ptext = params_file(route) if args.format in MISSION_FORMATS else None
        params = out.with_suffix(".params") if ptext is not None else None
        if params is not None:
            if same_file(params, src) or params == out:
                raise UsageError(f"--out: the parameter file {str(params)!r} beside it would "
                                 "overwrite the input mission or the mission itself")
            check_target(params, "--out", [src], "input mission")
    bad = [line for r in routes for line in r.violations()]
    for line in bad:
        print(f"fireswarm: {line}", file=sys.stderr)
    if bad and not args.force:
        print("fireswarm: error: route NOT CLEAR; nothing written (--force writes it "
              "anyway)", file=sys.stderr)
        return EXIT_NOT_CLEAR
    if args.all_uavs:  # every file at once, and none of an earlier, larger fleet left beside
        with OutputFolder(out_dir, "--all-uavs", _fleet_owns) as folder:
            for name, text in files.items():
                write_atomic(folder.stage / name, text, "--all-uavs")
            folder.publish(last="fleet.json")
        where = str(out_dir / "fleet.json")
    else:
        if params is not None:
            write_atomic(params, ptext, "--out", [src], "input mission")
        write_atomic(out, files[out.name], "--out", [src], "input mission")
        where = str(out) + (f" and {params}" if params is not None else "")
    for r in routes:
        _say(args, _route_line(r))
        if "tolerance" in r.info:
            print(f"fireswarm: warning: {r.name}: thinned at tolerance {r.info['tolerance']:g} "
                  f"(not {args.tolerance:g}) to fit --max-items {opts.max_items}: the route "
                  f"departs from the planned path by up to that much", file=sys.stderr)
        close = sum(leg.close for leg in r.legs)
        if close:
            print(f"fireswarm: warning: {r.name}: {close} waypoint(s) closer than the "
                  f"{r.accept_radius:g} m acceptance radius (kept: the straight segments "
                  "need them)", file=sys.stderr)
        if r.feasible and r.reserve < r.vehicle.tracking_margin:
            print(f"fireswarm: warning: {r.name} keeps the clearance margin but only "
                  f"{r.reserve:.3f} m of the vehicle's {r.vehicle.tracking_margin:g} m "
                  f"tracking margin above it", file=sys.stderr)
    _say(args, f"wrote {where}" + (f" and {len(files) - 1} route files" if args.all_uavs
                                     else ""))
    return EXIT_NOT_CLEAR if bad else 0


def _route_line(r) -> str:
    """The command's line on an exported route: items, legs, the return altitude, the
    verdict and the reserve above the clearance margin."""
    n = sum(it.local is not None for it in r.items)
    kinds = ",".join(sorted({leg.kind for leg in r.legs}))
    ret = (f", return at {r.return_alt_m:.1f} m above home" if r.return_alt_m is not None
           else "")
    reserve = 0.0 if -1e-6 < r.reserve < 0.0 else r.reserve  # within the check's tolerance
    verdict = (f"clear, {reserve:.3f} m above the clearance margin at least" if r.feasible
               else "NOT CLEAR")
    fence = (f"; fence {len(r.fence)} vertices up to {r.fence_alt_m:g} m above home, "
             f"{len(r.rally)} rally points" if r.fence else "")
    return (f"{r.name}: {len(r.items)} items ({n} positioned, {r.options.alt_frame} "
            f"altitudes) over {len(r.legs)} legs [{kinds}]{ret}; {verdict}{fence}")


#: The OS errors of a file the user named that the command reports as bad input (one line,
#: exit 2): missing, unreadable, a folder given as a file or a file as a folder. (A failed
#: write, a full disk included, is already a :class:`swarm.runtime.fileio.OutputError`; a scenario,
#: DEM or mission file that cannot be read is its module's InputError.) Any other OSError
#: (a reset connection, an I/O error) is not the user's mistake and exits 1.
USER_FILE_ERRORS = (FileNotFoundError, PermissionError, IsADirectoryError, NotADirectoryError)


def _user_errors() -> tuple[type[BaseException], ...]:
    """What the command reports as bad input (one line, exit 2): every
    :class:`trajopt.base.errors.InputError`; this module's :class:`UsageError` and
    :class:`swarm.runtime.fileio.OutputError`, which stay ValueErrors so that ``fireswarm --help``
    imports no numerical code (``trajopt`` loads its core on import); and
    :data:`USER_FILE_ERRORS`. Anything else is a bug (exit 1). Imported here, when an error
    is being reported."""
    from trajopt.base.errors import InputError

    return (InputError, UsageError, OutputError, *USER_FILE_ERRORS)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``fireswarm`` console script."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    if args.quiet and args.verbose:
        parser.error("-q/--quiet and -v/--verbose exclude each other")
    logging.basicConfig(level=logging.WARNING, format="fireswarm: %(name)s: %(message)s")
    verbose = None
    if args.verbose:  # the library's INFO log on stderr, for this call only
        verbose = logging.StreamHandler(sys.stderr)
        verbose.setFormatter(logging.Formatter("fireswarm: %(name)s: %(message)s"))
        for name in ("swarm", "trajopt"):
            logging.getLogger(name).addHandler(verbose)
            logging.getLogger(name).setLevel(logging.INFO)
            logging.getLogger(name).propagate = False
    handlers = {"mission": _cmd_mission, "scenario": _cmd_scenario, "assess": _cmd_assess,
                "export": _cmd_export, "view": _cmd_view, "monitor": _cmd_monitor}
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        return handlers[args.command](args)
    except BrokenPipeError:  # `fireswarm ... | head`: the reader left; not an error of ours
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("fireswarm: interrupted; nothing of this run was written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as e:
        if not isinstance(e, _user_errors()):
            # a bug of ours, not bad input: the traceback, and exit 1
            traceback.print_exc(file=sys.stderr)
            print(f"fireswarm: internal error ({type(e).__name__}): this is a bug, not bad "
                  "input; please report it with the traceback above", file=sys.stderr)
            return EXIT_INTERNAL
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"fireswarm: error: {msg}", file=sys.stderr)
        return EXIT_USAGE
    finally:
        if verbose is not None:
            for name in ("swarm", "trajopt"):
                logging.getLogger(name).removeHandler(verbose)
                logging.getLogger(name).setLevel(logging.NOTSET)
                logging.getLogger(name).propagate = True


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
