"""The ``warp-rover`` command line.

Exit codes (:mod:`warp_rover.cli.faults`): 0 success, 1 no plan, 2 bad input, 3 an
internal error (a bug: one line, the traceback in ``--out/error.log``), 4 the environment
failed the run (a full disk, a read-only filesystem), 130 interrupted by SIGINT, 143
terminated by SIGTERM (temporary files removed in both cases).

Importing this module imports :mod:`warp_rover.cli.signals` and ``sys`` only; :func:`main`
installs the signal handlers before it imports anything else (the package's own
``__init__`` loads nothing either).

Every command validates its ``--out``, its program and its scene (the memory estimate and
the poses included, where the scene file gives the map's extent) before it loads a
kernel or writes a byte.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import InputError
from .faults import EXIT_BAD_INPUT, EXIT_SIGINT, EXIT_SIGTERM, check_out_dir, handle_faults
from .signals import Terminated, end_process, exit_on_late_signals, signals_raise

__all__ = ["build_parser", "main"]


def _load(args, *, start: bool = True, goal: bool = True):
    """The validated scene of ``args``: ``--seed`` applied, its memory estimate within
    the limit, and its start (and, with ``goal``, its goal) on the map when the scene
    file gives the map's extent. Imports no Warp."""
    from ..scene import load_scene
    from ..scene.footprint import require_on_map
    from ..terrain.budget import check_memory, declared_extent

    scene = load_scene(args.scene)
    if getattr(args, "seed", None) is not None:
        import dataclasses

        if not 0 <= args.seed < 2**63:
            raise InputError(f"--seed: expected an integer in [0, 2^63), got {args.seed}")
        scene = dataclasses.replace(
            scene, terrain=dataclasses.replace(scene.terrain, seed=args.seed)
        )
    check_memory(scene)
    extent = declared_extent(scene)
    if extent is not None and start:
        require_on_map(scene.file, scene.pose_keys[0], scene.start, extent, vehicle=scene.vehicle)
    if extent is not None and goal:
        require_on_map(scene.file, scene.pose_keys[1], scene.goal, extent)
    return scene


def _cmd_terrain(args) -> int:
    from .terrain import run_terrain

    check_out_dir(args.out)
    scene = _load(args, start=False, goal=False)  # a terrain has no start
    return run_terrain(scene, Path(args.out), quiet=args.quiet)


def _world(args, scene, *, goal: bool = True):
    """The scene's world, its start (and, with ``goal``, its goal) checked to lie on the
    map: off the map is bad input (exit 2), not a search without a plan."""
    from ..world import World

    world = World(scene, device=args.device)
    world.require_on_map(scene.pose_keys[0], scene.start, footprint=True)
    if goal:
        world.require_on_map(scene.pose_keys[1], scene.goal)
    return world


def _check_device(args):
    from ..device import check_device

    check_device(args.device)


def _outputs(args):
    """The :class:`~warp_rover.io.outputs.OutputSet` of ``--no-usd``, ``--no-plot``
    and ``--usda``."""
    from ..io.outputs import OutputSet

    return OutputSet.from_flags(no_usd=args.no_usd, no_plot=args.no_plot, usda=args.usda)


def _cmd_simulate(args) -> int:
    from ..pipeline.program import parse_program

    check_out_dir(args.out)
    program = parse_program(args.program)
    if args.duration is not None and not (0 < args.duration <= 3600):
        raise InputError(f"--duration: expected 0 < S <= 3600, got {args.duration}")
    scene = _load(args, goal=program.kind == "plan")  # a program drives from the start
    if program.kind == "plan":
        from ..planning.replay import check_map

        check_map(program.plan, scene, program.plan_file)  # another map: before any work
    _check_device(args)
    from .simulate import run_simulate

    world = _world(args, scene, goal=program.kind == "plan")
    return run_simulate(
        world,
        program,
        Path(args.out),
        duration=args.duration,
        outputs=_outputs(args),
        quiet=args.quiet,
    )


def _cmd_plan(args) -> int:
    check_out_dir(args.out)
    scene = _load(args)
    _check_device(args)
    from .plan import run_plan

    world = _world(args, scene)
    return run_plan(
        world,
        Path(args.out),
        physics=args.physics == "on",
        nominal=args.nominal,
        outputs=_outputs(args),
        quiet=args.quiet,
    )


def _cmd_drive(args) -> int:
    from ..driving import DriveParams
    from ..pipeline.drive import load_truth

    check_out_dir(args.out)
    params = DriveParams(
        replans=args.replans,
        wall_budget_s=args.wall_budget,
        replan=not args.no_replan,
        learn=not args.no_learn and not args.no_replan,
    )
    scene = _load(args)
    truth = load_truth(scene, truth=args.truth, truth_seed=args.truth_seed)  # before any work
    _check_device(args)
    from .drive import run_drive

    world = _world(args, scene)
    return run_drive(
        world,
        truth,
        Path(args.out),
        params=params,
        nominal=args.nominal,
        outputs=_outputs(args),
        quiet=args.quiet,
    )


def _cmd_scene(args) -> int:
    check_out_dir(args.out)
    scene = _load(args)
    _check_device(args)
    from .scene import run_scene

    return run_scene(_world(args, scene), Path(args.out), usda=args.usda, quiet=args.quiet)


def _cmd_batch(args) -> int:
    from ..batch import run_from_args

    check_out_dir(args.out)
    return run_from_args(args)


def _cmd_scenes(args) -> int:
    from importlib import resources

    import tomllib

    from ..errors import SceneError
    from ..scene import bundled_scene_names, load_scene

    for name in bundled_scene_names():
        try:
            description = load_scene(name).description
        except SceneError as e:
            # A DEM scene whose data is not on this machine (the shared DEMs are not
            # shipped): listed with what it needs, not a failed listing.
            path = resources.files("warp_rover.scenes") / f"{name}.toml"
            doc = tomllib.loads(path.read_text(encoding="utf-8"))
            why = f"{e.key}: expected {e.expected}, got {e.got}"
            description = f"{doc.get('description', '')} [not loadable here: {why}]"
        print(f"{name:28s} {description}")
    return 0


def _cmd_bench(args) -> int:
    log = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    if args.soil:
        return _bench_soil(args)
    if args.closed_loop is not None:
        return _bench_closed_loop(args, log)
    if args.seed is not None and args.suite is None:
        raise InputError("--seed: expected together with --suite N or --closed-loop N")
    if (args.uncertain or args.truths is not None) and args.suite is None:
        raise InputError("--uncertain/--truths: expected together with --suite N")
    if args.truths is not None and not args.uncertain:
        raise InputError("--truths: expected together with --uncertain")
    if args.suite is not None:
        if args.suite < 1 or (args.seed or 0) < 0:
            raise InputError(
                f"--suite/--seed: expected N >= 1 and S >= 0, got {args.suite} and {args.seed}"
            )
        if args.uncertain:
            return _bench_uncertain(args, log)
        from ..bench.suite import format_suite_table, run_suite

        out = Path(args.out or "out/suite.json")
        check_out_dir(str(out.parent), flag="--out (its folder)")
        report = run_suite(args.suite, args.seed or 0, out=out, log=log)
        print(format_suite_table(report))
        if not args.quiet:
            print(f"bench: wrote {out}", file=sys.stderr)
        return 0
    from ..bench import format_table, run_bench

    args.out = args.out or "out/bench.json"
    check_out_dir(str(Path(args.out).parent), flag="--out (its folder)")
    report = run_bench(args.quick, Path(args.out), args.scenes, log=log)
    print(format_table(report))
    if not args.quiet:
        print(f"bench: wrote {args.out}", file=sys.stderr)
    return 0 if report["cross_checks_agree"] and not report["errors"] else 1


def _bench_soil(args) -> int:
    """``bench --soil``: the single-wheel testbed (``bench.single_wheel``), its table on
    stdout, the report as JSON in ``--out`` (default out/soil.json) and the plot beside
    it (soil.png)."""
    from ..bench.machine import provenance
    from ..bench.single_wheel import plot_report, report_text, soil_report
    from ..io.atomic import write_json

    out = Path(args.out or "out/soil.json")
    check_out_dir(str(out.parent), flag="--out (its folder)")
    rep = soil_report(quick=args.quick)
    print(report_text(rep))
    command = "warp-rover bench --soil" + (" --quick" if args.quick else "")
    write_json(out, {"provenance": provenance(command), **rep})
    try:
        plot_report(rep, out.with_suffix(".png"))
    except ImportError:  # matplotlib is an optional dependency
        pass
    return 0


def _bench_closed_loop(args, log) -> int:
    """``bench --closed-loop N``: drives on truths at 100-55% of the map's friction,
    nominal and robust, open loop, replanning, and replanning with learning
    (``bench.closed_loop``): the JSON, a plot beside it, the table."""
    if args.suite is not None or args.uncertain or args.truths is not None or args.quick:
        raise InputError("--closed-loop: expected without --suite, --uncertain, --truths, --quick")
    if not 1 <= args.closed_loop <= 1000 or (args.seed or 0) < 0:
        raise InputError(
            f"--closed-loop/--seed: expected 1 <= N <= 1000 and S >= 0, got "
            f"{args.closed_loop} and {args.seed}"
        )
    from ..bench.closed_loop import format_closed_loop_table, plot_closed_loop, run_closed_loop
    from ..bench.machine import provenance
    from ..io.atomic import write_json

    out = Path(args.out or "out/closed-loop.json")
    check_out_dir(str(out.parent), flag="--out (its folder)")
    command = f"warp-rover bench --closed-loop {args.closed_loop} --seed {args.seed or 0}"
    head = provenance(command)
    report = run_closed_loop(
        args.closed_loop,
        args.seed or 0,
        log=log,
        on_scene=lambda so_far: write_json(out, {"provenance": head, **so_far}),
    )
    write_json(out, {"provenance": head, **report})
    try:
        plot_closed_loop(report, out.with_suffix(".png"))
    except ImportError as e:
        print(f"warp-rover: {e}; {out} is still written", file=sys.stderr)
    print(format_closed_loop_table(report))
    if not args.quiet:
        print(f"bench: wrote {out}", file=sys.stderr)
    return 0


def _bench_uncertain(args, log) -> int:
    """``bench --suite N --uncertain``: the uncertain suite, planned three ways and scored
    on fresh truths (``bench.uncertain``)."""
    truths = 20 if args.truths is None else args.truths
    if not 1 <= truths <= 1000:
        raise InputError(f"--truths: expected 1 to 1000 truths per plan, got {truths}")
    from ..bench.machine import provenance
    from ..bench.uncertain import format_uncertain_table, run_uncertain_suite
    from ..io.atomic import write_json

    out = Path(args.out or "out/uncertain-suite.json")
    check_out_dir(str(out.parent), flag="--out (its folder)")
    command = f"warp-rover bench --suite {args.suite} --seed {args.seed or 0} --uncertain"

    def save(report: dict) -> None:
        # After every scene (atomically): a long run that stops keeps the scenes it did.
        write_json(out, {"provenance": provenance(command), **report})

    report = run_uncertain_suite(args.suite, args.seed or 0, truths=truths, log=log, partial=save)
    save(report)
    print(format_uncertain_table(report))
    if not args.quiet:
        print(f"bench: wrote {out}", file=sys.stderr)
    return 0


def _cmd_warmup(args) -> int:
    import time

    _check_device(args)
    from ..aot import warm

    t0 = time.perf_counter()
    done = warm(args.device, package=args.package)
    if not args.quiet:
        where = done["kernel_cache"] + (f" and {done['package_cache']}" if args.package else "")
        print(
            f"warmup: {len(done['modules'])} kernel modules ready for {args.device} in {where} "
            f"({time.perf_counter() - t0:.1f} s)",
            file=sys.stderr,
        )
    return 0


def build_parser():
    """The parser of ``warp-rover`` and its subcommands (an ``argparse.ArgumentParser``);
    building it imports no Warp."""
    import argparse

    class OneLineParser(argparse.ArgumentParser):
        """Usage errors on one line, ``warp-rover: error: COMMAND: ...``, naming the
        flag (argparse prints the usage and the error on 2-3 lines)."""

        def error(self, message: str):
            text = " ".join(message.split())
            print(f"warp-rover: error: {self.prog.split()[-1]}: {text}", file=sys.stderr)
            raise SystemExit(EXIT_BAD_INPUT)

    p = OneLineParser(
        prog="warp-rover",
        description="Physics-in-the-loop motion planning for a six-wheeled off-road rover. "
        "Exit codes: 0 success, 1 no plan, 2 bad input, 3 internal error, 4 environment "
        "failure (a full disk), 130 SIGINT, 143 SIGTERM.",
    )
    p.add_argument("--debug", action="store_true", help="print the traceback of an internal error")
    sub = p.add_subparsers(dest="command", required=True)
    _add_parser = sub.add_parser

    def add_parser(*a, **kw):  # every subcommand takes --debug too, after its name
        sp = _add_parser(*a, **kw)
        sp.add_argument(
            "--debug",
            action="store_true",
            default=argparse.SUPPRESS,
            help="print the traceback of an internal error",
        )
        return sp

    sub.add_parser = add_parser

    t = sub.add_parser("terrain", help="build the terrain model, print and write its summary")
    t.add_argument("scene", help="scene file or bundled scene name")
    t.add_argument("--out", default="out", help="output folder (default: out)")
    t.add_argument("--quiet", action="store_true")
    t.set_defaults(func=_cmd_terrain)

    def common(sp):
        sp.add_argument("scene", help="scene file or bundled scene name")
        sp.add_argument("--out", default="out", help="output folder (default: out)")
        sp.add_argument("--device", default="cpu", help="Warp device: cpu or cuda")
        sp.add_argument("--seed", type=int, default=None, help="override the terrain seed")
        sp.add_argument("--usda", action="store_true", help="write text USD (trajectory.usda)")
        sp.add_argument("--no-usd", action="store_true", help="do not write the USD file")
        sp.add_argument("--no-plot", action="store_true", help="do not draw the PNG")
        sp.add_argument("--quiet", action="store_true", help="no progress on stderr")

    pl = sub.add_parser("plan", help="plan a physically executable motion to the goal")
    common(pl)
    pl.add_argument(
        "--physics",
        choices=("on", "off"),
        default="on",
        help="off: geometric-only ablation (still validated by simulation)",
    )
    pl.add_argument(
        "--nominal",
        action="store_true",
        help="plan on the map as if it were exact, even with an [uncertainty] table",
    )
    pl.set_defaults(func=_cmd_plan)

    si = sub.add_parser("simulate", help="simulate a program from the start pose")
    common(si)
    si.add_argument(
        "--program",
        required=True,
        help="hold | drive:V,OMEGA,SECONDS | path:FILE | plan:PLAN.json (replay a plan)",
    )
    si.add_argument("--duration", type=float, default=None, help="simulated time [s]")
    si.set_defaults(func=_cmd_simulate)

    dr = sub.add_parser(
        "drive", help="drive the plan on a truth the map got wrong: monitor, learn, replan"
    )
    common(dr)
    which = dr.add_mutually_exclusive_group(required=True)
    which.add_argument("--truth", help="the terrain as it really is: a scene over the same map")
    which.add_argument(
        "--truth-seed",
        type=int,
        metavar="N",
        help="the truth is sample N of the scene's [uncertainty] (a stream the planner never "
        "draws from)",
    )
    dr.add_argument(
        "--nominal", action="store_true", help="plan on the map (and the belief) as if exact"
    )
    dr.add_argument("--replans", type=int, default=10, help="replan budget (default 10)")
    dr.add_argument(
        "--wall-budget",
        type=float,
        default=1800.0,
        metavar="S",
        help="the drive's wall-clock budget [s], planning included (default 1800)",
    )
    dr.add_argument(
        "--no-replan", action="store_true", help="open loop: the first plan to its end or failure"
    )
    dr.add_argument("--no-learn", action="store_true", help="replan on the map as given")
    dr.set_defaults(func=_cmd_drive)

    sc = sub.add_parser("scene", help="write the scene as scene.usd, for review before planning")
    sc.add_argument("scene", help="scene file or bundled scene name")
    sc.add_argument("--out", default="out", help="output folder (default: out)")
    sc.add_argument("--device", default="cpu", help="Warp device: cpu or cuda")
    sc.add_argument("--seed", type=int, default=None, help="override the terrain seed")
    sc.add_argument("--usda", action="store_true", help="write text USD (scene.usda)")
    sc.add_argument("--quiet", action="store_true", help="no summary line on stderr")
    sc.set_defaults(func=_cmd_scene)

    from ..batch import add_arguments as add_batch_arguments

    b = sub.add_parser("batch", help="plan many start/goal queries in parallel processes")
    add_batch_arguments(b)
    b.set_defaults(func=_cmd_batch)

    be = sub.add_parser("bench", help="performance figures: print a table, write JSON")
    be.add_argument(
        "--quick",
        action="store_true",
        help="small sizes and the flat scene only (CI smoke test, < 2 min)",
    )
    be.add_argument(
        "--out",
        default=None,
        help="JSON report file (default: out/bench.json; with --suite: out/suite.json)",
    )
    be.add_argument(
        "--suite",
        type=int,
        default=None,
        metavar="N",
        help="instead: plan N generated scenes three ways (two-level, physics off, two-stage)",
    )
    be.add_argument(
        "--seed", type=int, default=None, metavar="S", help="the suite's seed (default 0)"
    )
    be.add_argument(
        "--uncertain",
        action="store_true",
        help="with --suite: scenes with an [uncertainty] table, planned nominal, worst-case "
        "and robust, each plan scored on fresh truths",
    )
    be.add_argument(
        "--truths", type=int, default=None, metavar="K", help="with --uncertain: truths a plan"
    )
    be.add_argument(
        "--closed-loop",
        type=int,
        default=None,
        metavar="N",
        help="instead: drive N uncertain-suite scenes on truths at 100/85/70/55%% of the "
        "map's friction, nominal and robust, open loop, replanning, replanning and learning "
        "(default out/closed-loop.json and .png)",
    )
    be.add_argument(
        "--scenes",
        nargs="+",
        metavar="NAME",
        default=None,
        help="scenes to plan (default: all bundled; --quick: flat)",
    )
    be.add_argument(
        "--soil",
        action="store_true",
        help="instead: the single-wheel testbed on soft soil against Bekker, Wong-Reece and"
        " Ding et al. 2011 (default --out out/soil.json, plot beside it)",
    )
    be.add_argument("--quiet", action="store_true", help="no progress on stderr")
    be.set_defaults(func=_cmd_bench)

    w = sub.add_parser(
        "warmup", help="compile every kernel now (a worker image's build step), not on first use"
    )
    w.add_argument("--device", default="cpu", help="Warp device: cpu or cuda")
    w.add_argument(
        "--package",
        action="store_true",
        help="also store the CPU kernels in the installed package, for any kernel cache",
    )
    w.add_argument("--quiet", action="store_true", help="no summary line on stderr")
    w.set_defaults(func=_cmd_warmup)

    s = sub.add_parser("scenes", help="list the bundled scenes")
    s.set_defaults(func=_cmd_scenes)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run ``warp-rover`` with ``argv`` (default: ``sys.argv[1:]``); return the exit code.

    The signal handlers go in first. Called without ``argv`` (the console script,
    ``python -m warp_rover.cli``) it does not return: a signal after the command has
    finished still ends the process with 130 / 143 and one line, and the process ends
    through :func:`~warp_rover.cli.signals.end_process`."""
    script = argv is None
    with signals_raise(restore=not script):
        try:
            parser = build_parser()
            try:
                args = parser.parse_args(argv)
            except SystemExit as e:  # argparse: bad usage is bad input
                return EXIT_BAD_INPUT if e.code not in (0, None) else 0
            args._restore_signals = not script
            code = handle_faults(lambda: int(args.func(args)), args)
        except KeyboardInterrupt:  # before the command ran, or just after it returned
            print("warp-rover: interrupted (SIGINT)", file=sys.stderr, flush=True)
            code = EXIT_SIGINT
        except Terminated:
            print("warp-rover: terminated (SIGTERM)", file=sys.stderr, flush=True)
            code = EXIT_SIGTERM
        if script:
            exit_on_late_signals()
    if script:
        end_process(code)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
