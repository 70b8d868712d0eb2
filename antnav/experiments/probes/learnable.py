"""Why nothing is learnt in fig6a: which evolution events rewrite the rules that act at the
obstacle, and what frozen rule bases do in the arena itself.

    python -m antnav.experiments.probes.learnable probe --seeds 330-334 --out runs/fig6a-learnable
    python -m antnav.experiments.probes.learnable trials RUN_FOLDER ... --sets solo
    python -m antnav.experiments.probes.learnable stage runs/fig6a-stage --variants A,B

``probe`` runs the pheromone-off arm of a scenario (default fig6a, profile default, its full
length) seed by seed, stepped as every in-process run is (antnav.Swarm), and follows every
rule *life* (a rule slot from the tick it was written, at the start or by an evolution event,
to the tick it is written again): how often it acted, where, and which event ended it. It
writes ``seed-S/run/`` (the run folder, as launch.py --inprocess), ``seed-S/lives.json``,
``seed-S/trials.json`` and, over the seeds, ``learnable.json`` and ``findings.md``.

Situations (robot centre, current target): **behind** the obstacle is within 100 d.u. of it
with the straight line to the target crossing it (the robot must go round). A stretch of
consecutive ticks behind is an *approach*; it ends **round** (the next tick has the target in
sight, no collision in the stretch), in a **collision** (with anything), in **monotony**, or
**backed off** (out of the 100 d.u. with the line still crossing). The rules that acted in an
approach that ended round are the rules that took the robot round the obstacle.

``trials`` drives frozen rule bases (the final ones of a run, and the random ones its robots
started from) through trials in a **world** (world.sim.World, its physics and events; the
brain with ``learning=False``: it retraces after a collision as in a run, but no evolution
rewrites a rule), one robot alone, each trial until the first capture or 1,500 ticks:

- ``leg``: in the run's own arena (its summary's scenario), the robot at a target's centre
  with the next target its current one, at 8 headings (0, 45, ..., 315): one leg of the
  capture cycle from each target (16 trials for two targets);
- ``wall``: the learning test's 9 wall trials (antnav.experiments.trials) as a world
  scenario each, beside the learning test's own loop on the same rule bases, so the loop's
  difference from the world (it refuses a move into a wall where the world slides;
  docs/ARCHITECTURE.md) is measured on the rule bases that matter here.

Each robot's final rule base is paired with its own random one (Wilcoxon signed-rank over
robots, antnav.experiments.stats.paired). Seeds 100-299 are refused (reserved:
antnav.base.values.seed_list).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from antnav.base import values
from antnav.base.console import Parser, checked
from antnav.base.settings import load_profile
from antnav.world.scenario import load_scenario

from .arena import Arena
from .learnable_report import report
from .lives import analyse_run, extras, followed_run
from .stage import stage_report, stage_rows
from .world_trials import paired_trials, run_trials

PROG = "python -m antnav.experiments.probes.learnable"
def probe_seed(scenario_name: str, seed: int, profile_name: str, ticks: int | None,
               out: Path, sets: Sequence[str] = ("solo", "leg", "wall")) -> dict:
    """One seed's run with its rule lives followed, and its world trials, written into
    ``out/seed-S`` (or read back from there when already done)."""
    folder = out / f"seed-{seed}"
    done = folder / "lives.json"
    if done.is_file() and (folder / "trials.json").is_file() \
            and "extras" in json.loads(done.read_text()):
        return {"seed": seed, "ran": False, "lives": json.loads(done.read_text()),
                "trials": json.loads((folder / "trials.json").read_text())}
    profile = load_profile(profile_name)
    scenario = load_scenario(scenario_name)
    ticks = ticks or scenario.ticks
    swarm, xy, target, winner, writes, turn, speed = followed_run(
        scenario, scenario.robots, ticks, seed, profile)
    run_dir = folder / "run"
    run_dir.mkdir(parents=True, exist_ok=True)
    swarm.write(run_dir, render=False)
    lives = analyse_run(scenario, profile, xy, target, winner, writes, swarm.world.event_log)
    lives["totals"] = {k: swarm.world.totals()[k] for k in
                       ("collisions", "captures", "monotony", "intact_trails")}
    lives["extras"] = extras(Arena.of(scenario, profile.world), xy, target, turn, speed,
                             swarm.world.event_log, profile.body.min_speed)
    done.write_text(json.dumps(lives, indent=1) + "\n")
    if (folder / "trials.json").is_file():  # an earlier probe's trials of the same run
        return {"seed": seed, "ran": True, "lives": lives,
                "trials": json.loads((folder / "trials.json").read_text())}
    trials = run_trials(run_dir, scenario_name, sets)
    (folder / "trials.json").write_text(json.dumps(trials, indent=1) + "\n")
    return {"seed": seed, "ran": True, "lives": lives, "trials": trials}


def parser() -> argparse.ArgumentParser:
    p = Parser(prog=PROG, description=__doc__,
               formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    pr = sub.add_parser("probe", help="runs with every rule life followed, and their trials")
    pr.add_argument("--profile", default="default")
    pr.add_argument("--scenario", default="fig6a")
    pr.add_argument("--seeds", default="330-334", help="e.g. 330-334 or 330,332 (100-299 "
                    "are reserved; default %(default)s)")
    pr.add_argument("--ticks", type=int, default=None, help="default: the scenario's")
    pr.add_argument("--sets", default="solo,leg,wall", help="which world trials (default "
                    "%(default)s)")
    pr.add_argument("--out", type=Path, required=True)
    tr = sub.add_parser("trials", help="the world trials of finished run folders, paired")
    tr.add_argument("runs", nargs="+", type=Path, help="run folders (summary.json, rules.npz)")
    tr.add_argument("--scenario", default=None, help="the runs' arena, NAME or FILE (default: "
                    "the built-in each run's summary names)")
    tr.add_argument("--sets", default="solo,leg,wall", help="which trials (default "
                    "%(default)s)")
    tr.add_argument("--out", type=Path, default=None, help="write the results as JSON here")
    st = sub.add_parser("stage", help="the declared stage's figures and rule, from a "
                        "calibrate --tables table3 folder")
    st.add_argument("folder", type=Path, help="calibrate's --out")
    st.add_argument("--variants", required=True,
                    help="the variants' names in the declared order, comma-separated")
    st.add_argument("--no-solo", action="store_true", help="skip the solo trials")
    return p


def main(argv: list[str] | None = None) -> int:
    p = parser()
    args = p.parse_args(argv)
    command = PROG + " " + " ".join(argv if argv is not None else sys.argv[1:])
    if args.command == "stage":
        return stage_command(args, command)
    if args.command == "trials":
        return trials_command(args)
    seeds = checked(p, values.seed_list, args.seeds, "--seeds")
    return probe_command(args, seeds, command)


def stage_command(args: argparse.Namespace, command: str) -> int:
    """stage.json and stage.md in the calibrate folder, and the report printed."""
    names = ["base", *(n.strip() for n in args.variants.split(",")
                       if n.strip() and n.strip() != "base")]
    rows = stage_rows(args.folder, names, solo=not args.no_solo)
    (args.folder / "stage.json").write_text(json.dumps(rows, indent=1) + "\n")
    text = stage_report(rows, command)
    (args.folder / "stage.md").write_text(text)
    print(text)
    return 0


def trials_command(args: argparse.Namespace) -> int:
    """The trials of each run (kept beside it), paired over all, printed and in ``--out``."""
    tests = []
    for run in args.runs:
        sets = tuple(x.strip() for x in args.sets.split(",") if x.strip())
        cache = run / f"world-trials-{'-'.join(sets)}.json"
        if cache.is_file():
            tests.append(json.loads(cache.read_text()))
            continue
        test = run_trials(run, args.scenario, sets)
        cache.write_text(json.dumps(test, indent=1) + "\n")
        tests.append(test)
    result = {"runs": [str(r) for r in args.runs], "paired": paired_trials(tests)}
    text = json.dumps(result, indent=1)
    if args.out:
        args.out.write_text(text + "\n")
    print(text)
    return 0


def probe_command(args: argparse.Namespace, seeds: list[int], command: str) -> int:
    """Every seed's probe, then learnable.json and findings.md over the seeds."""
    args.out.mkdir(parents=True, exist_ok=True)
    per_seed = []
    for seed in seeds:
        started = time.perf_counter()
        res = probe_seed(args.scenario, seed, args.profile, args.ticks, args.out,
                         tuple(x.strip() for x in args.sets.split(",") if x.strip()))
        print(f"seed {seed}: " + (f"ran in {time.perf_counter() - started:.0f} s"
                                  if res["ran"] else "on disk"), file=sys.stderr)
        per_seed.append(res)
    result = {"scenario": args.scenario, "profile": args.profile, "seeds": seeds,
              "per_seed": per_seed,
              "paired_trials": paired_trials([s["trials"] for s in per_seed])}
    (args.out / "learnable.json").write_text(json.dumps(result, indent=1) + "\n")
    (args.out / "findings.md").write_text(report(result, command))
    print(f"wrote {args.out / 'findings.md'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
