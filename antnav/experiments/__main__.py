"""``python -m antnav.experiments reproduce table2|table3|table4|all``: the paper's experiments;
``python -m antnav.experiments calibrate``: reconstruction variants on the pheromone-off arm;
``python -m antnav.experiments learning RUN_DIR``: the direct test of learning;
``python -m antnav.experiments compare OUT [OUT ...]``: finished experiments side by side;
``python -m antnav.experiments controls LEARNER CONTROL``: the learner against a control."""

from __future__ import annotations

import argparse
import json
import sys

from antnav.base.console import Parser
from antnav.base.settings import DEFAULT, ProfileError, load_profile
from antnav.robot.brain import ABLATIONS
from antnav.world.scenario import ScenarioError

from . import calibrate, compare, controls, learning
from .cluster import ClusterError, dask_logs_to
from .paper import TABLES
from .report import write_report
from .runner import add_run_arguments, check_run_arguments
from .sweep import plan_sweep, run_sweep

# reproduce --learning: the test's depth; "none" maps to plan_sweep's "".
LEARNING = ("all", "final", "none")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = Parser(prog="python -m antnav.experiments", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("reproduce", help="run a table's experiment and write its report")
    r.add_argument("table", choices=[*TABLES, "all"])
    add_run_arguments(r, seeds=10, scale=1.0, scale_text="1.0", out="runs/experiments",
                      writes="report.md and figures")
    r.add_argument("--profile", default=DEFAULT, metavar="NAME|FILE",
                   help="the reconstruction's values: built-in profile or file (default "
                        "%(default)s; docs/CONFIG.md)")
    r.add_argument("--learning", choices=LEARNING, default="all",
                   help="the learning test after each run: on every kept rule base (all, the "
                        "default), the final one only (final: no figure of captures against "
                        "the tick) or none (the report says it was not run); "
                        "docs/EXPERIMENTS.md")
    r.add_argument("--arena", action="append", default=[], metavar="TABLE=SCENARIO",
                   help="run a table in another arena, a built-in scenario or a file (e.g. "
                        "table3=fig6a-small-obstacle, the reading of the lost Figure 6(a) "
                        "chosen in docs/research/fig6a-learnable.md); repeatable")
    r.add_argument("--ablate", choices=[a for a in ABLATIONS if a], default="",
                   help="switch one part of the pheromone mechanism off in every run, to "
                        "measure what carries its effect (docs/EXPERIMENTS.md)")
    calibrate.add_parser(sub)
    learning.add_parser(sub)
    compare.add_parser(sub)
    controls.add_parser(sub)
    args = p.parse_args(argv)
    if args.command in ("learning", "compare", "controls"):
        return args
    if args.command == "calibrate":
        calibrate.check_args(p, args)
        return args
    check_run_arguments(p, args, min_seeds=2, why=" (a test needs two runs per arm)")
    args.arena = calibrate.parse_arenas(p, args.arena)
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.command == "learning":
        return learning.main(args)
    if args.command == "compare":
        return compare.main(args)
    if args.command == "controls":
        return controls.main(args)
    if args.command == "calibrate":
        return calibrate.main(args)
    try:
        profile = load_profile(args.profile)
    except ProfileError as exc:
        print(f"error: --profile {exc}", file=sys.stderr)
        return 2
    tables = list(TABLES) if args.table == "all" else [args.table]
    args.out.mkdir(parents=True, exist_ok=True)
    try:
        specs = plan_sweep(tables, seeds=args.seeds, first_seed=args.first_seed,
                           profile=profile, scale=args.scale, out=args.out,
                           learning="" if args.learning == "none" else args.learning,
                           # The random baselines depend on the seed, not on the arm: the on
                           # and off run of a seed share them (antnav.experiments.learning).
                           learning_cache=args.out / "learning-cache", arenas=args.arena,
                           ablate=args.ablate)
    except (ScenarioError, ValueError) as exc:  # an --arena that names no scenario
        print(f"error: --arena {exc}", file=sys.stderr)
        return 2
    where = f"cluster {args.cluster}" if args.cluster else f"{args.jobs} jobs"
    print(f"experiment: {', '.join(tables)}; {args.seeds} seeds x on/off = {len(specs)} runs, "
          f"scale {args.scale:g}, profile {profile.name}, {where}; output in "
          f"{args.out}", file=sys.stderr)
    try:
        with dask_logs_to(args.out / "logs" / "cluster.log" if args.cluster else None):
            timing = run_sweep(specs, jobs=args.jobs, cluster=args.cluster).timing
    except ClusterError as exc:
        print(f"error: {exc}; finished runs are kept (the same command resumes)",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: finished runs are kept; run the same command to resume",
              file=sys.stderr)
        return 130
    (args.out / "timing.json").write_text(json.dumps(timing, indent=2) + "\n")
    report = write_report(args.out, specs, args.scale, timing, profile,
                          learning=args.learning)
    print(f"report: {report}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
