"""Explain Table 3: where fig6a's robots spend their time, which rules win there, what the
light sensors read behind the obstacle, and the learning test of the runs.

    python -m antnav.experiments.probes.table3 --profile default --seeds 1-5 --ticks 40000 \\
        --out DIR
    python -m antnav.experiments.probes.table3 --profile default --seeds 1-3 --ticks 13333 \\
        --out DIR --override body.light_blocked=true --scenario my_arena.toml

Pheromone-off arm only (there is no option for the other arm); seeds 100-299 are refused. Each
seed runs in-process, stepped as every in-process run is (antnav.Swarm; a test checks
the totals are identical) while the probe records, every tick and robot, the pose, the
current target, the competition's inputs (6 front IR, 8 light readings) and the turn and
speed step commanded. It writes into DIR:

- ``seed-S/run/``: the run folder launch.py --inprocess writes (summary.json, events.csv,
  trails.csv, rules.npz, ...) and learning.json (antnav.experiments.learning.examine_run);
  ``seed-S/trace.npz`` the recording. A seed whose files are there for the same scenario,
  ticks and profile values is not run again (the analysis is).
- ``occupancy.png``: robot centres over the arena (all robots, all ticks, mean over seeds),
  and the first and last quarter of the run;
- ``probe.json``: every figure below; ``findings.md``: the same as tables, with the command.

Per seed: the events (where and when; collisions at a wall or the obstacle), what follows
each capture (an intact trail, or the collision or monotony that broke it), the pace and the
commands the winners gave; time per region, spinning (the legacy circling test's window and
threshold) and beside other robots; per situation of the last quarter, the winners of the
final and of the starting rule bases on the readings met there; the light readings behind
the obstacle; the learning test; and the shortest routes a trail can take in the arena.

Regions (robot centre; the first that applies): near a target (within 100 d.u. of its
centre), near an obstacle (within 100 of the rectangle), along a wall (within 100 of a wall),
the open. For the rules, finer situations use the current target too: near a target heading
for it or just leaving it; near the obstacle with the target in sight; along the walls; the
open middle (a partition, in that order); and, overlapping them, behind the obstacle (within
100 of it, nearer one target, the line from the centre to the current target crossing it).

A "seeking" turn is the steering diagnostic's (world/sim.py): with the target more than 15
degrees off the heading, a turn towards it (+ turn is clockwise).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import tomllib
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from antnav.base import values
from antnav.base.console import Parser
from antnav.base.settings import Profile, ProfileError, apply_overrides, load_profile
from antnav.base.settings.brain_config import BodyInfo
from antnav.experiments import trials
from antnav.experiments.learning import examine_run, load_or_test, random_bases
from antnav.robot import rulebase
from antnav.world.scenario import Scenario, ScenarioError, load_scenario

from . import behaviour
from .arena import Arena, bearing_off, seeking, share
from .behaviour import CELL
from .light import light_probe
from .routes import optimum_legs
from .situations import populations, rules_in_situations
from .table3_report import report
from .trace import Trace, probe_run

PROG = "python -m antnav.experiments.probes.table3"
TRACE_FILE = "trace.npz"
META_FILE = "meta.json"


# -- the command line -------------------------------------------------------------------


def parse_override(text: str) -> tuple[str, str, object]:
    """``table.key=value`` with the value read as TOML (``true``, ``1500``, ``"parents"``);
    a bare word that is not TOML is taken as a string."""
    name, sep, raw = text.partition("=")
    table, dot, key = name.strip().partition(".")
    if not sep or not dot or not table or not key:
        raise ValueError(f"--override {text!r}: expected table.key=value, e.g. "
                         "body.light_blocked=true")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return table, key, value


def overrides_dict(items: Iterable[str]) -> dict:
    out: dict[str, dict] = {}
    for item in items:
        table, key, value = parse_override(item)
        out.setdefault(table, {})[key] = value
    return out


@dataclass(frozen=True)
class Job:
    scenario: str  # a built-in name or a file path
    seed: int
    ticks: int
    robots: int
    profile: str
    overrides: dict
    out: Path


def _meta(job: Job, profile) -> dict:
    return {"scenario": job.scenario, "seed": job.seed, "ticks": job.ticks,
            "robots": job.robots, "profile": profile.name, "overrides": job.overrides,
            "values_hash": profile.values_hash(), "pheromone": False}


def build_profile(name: str, overrides: dict) -> Profile:
    profile = load_profile(name)
    if overrides:
        label = ",".join(f"{t}.{k}={v}" for t, kv in overrides.items() for k, v in kv.items())
        profile = apply_overrides(profile, overrides, name=f"{profile.name}+{label}")
    return profile


def run_seed(job: Job) -> tuple[int, float, bool]:
    """Run (unless already on disk for the same values), write the run folder, the trace and
    the learning test. (seed, seconds, ran)."""
    profile = build_profile(job.profile, job.overrides)
    folder = job.out / f"seed-{job.seed}"
    meta = _meta(job, profile)
    meta_path = folder / META_FILE
    run_dir = folder / "run"
    if meta_path.is_file() and json.loads(meta_path.read_text()) == meta \
            and (folder / TRACE_FILE).is_file() and (run_dir / "learning.json").is_file():
        return job.seed, 0.0, False
    started = time.perf_counter()
    scenario = load_scenario(job.scenario)
    run, trace = probe_run(scenario, job.robots, job.ticks, job.seed, profile)
    run_dir.mkdir(parents=True, exist_ok=True)
    run.write(run_dir, render=False)
    trace.save(folder / TRACE_FILE)
    examine_run(run_dir)
    meta_path.write_text(json.dumps(meta, indent=1) + "\n")
    return job.seed, time.perf_counter() - started, True


def learning_summary(run_dir: Path) -> dict:
    test = load_or_test(run_dir)
    final = test.learnt[test.final_tick]
    by = {s: sum(final[r].captures[s] for r in test.robots) for s in trials.SITUATIONS}
    rnd = {s: sum(test.random[r].captures[s] for r in test.robots) for s in trials.SITUATIONS}
    return {"final_tick": test.final_tick, "learnt": test.total(),
            "random": test.random_total, "seeker_per_robot": test.seeker.total,
            "robots": len(test.robots), "trials_per_robot": len(trials.TRIALS),
            "by_situation": by, "random_by_situation": rnd,
            "by_tick": {t: test.total(t) for t in sorted(test.learnt)}}


# -- putting it together -----------------------------------------------------------------


def analyse(out: Path, scenario: Scenario, profile: Profile, seeds: Sequence[int],
            ticks: int) -> dict:
    arena = Arena.of(scenario, profile.world)
    body_info = BodyInfo.from_wire(profile.world.body.announce())
    per_seed = {}
    maps: dict[str, list[np.ndarray]] = {}
    for seed in seeds:
        folder = out / f"seed-{seed}"
        trace = Trace.load(folder / TRACE_FILE)
        summary = json.loads((folder / "run" / "summary.json").read_text())
        bases = rulebase.load_run(folder / "run")
        last = max(b.tick for b in bases)
        robots = sorted({b.robot for b in bases})
        final = populations([b for b in bases if b.tick == last], profile.brain, body_info)
        random = populations(random_bases(robots, seed, profile.brain, profile.world),
                             profile.brain, body_info)
        occ = behaviour.occupancy(arena, trace)
        for k, v in occ["maps"].items():
            maps.setdefault(k, []).append(v)
        # The world's steering share again, from the recorded turns: a check of the trace.
        x, y = trace.xy[:, :, 0].astype(float), trace.xy[:, :, 1].astype(float)
        cur = trace.target.astype(int)
        off = bearing_off(x, y, trace.heading.astype(float), arena.targets[cur, 0],
                          arena.targets[cur, 1])
        per_seed[seed] = {
            "totals": {k: summary["totals"][k] for k in
                       ("collisions", "captures", "monotony", "intact_trails", "mean_distance",
                        "mean_speed", "steering_share")},
            "steering_share_from_trace": share(seeking(off, trace.turn.astype(float))),
            "occupancy": occ["shares"],
            "spinning": occ["spinning"],
            "events": behaviour.event_places(arena, trace),
            "legs": behaviour.capture_legs(trace),
            "fates": behaviour.leg_fates(arena, trace),
            "pace": behaviour.speed_by_quarter(trace),
            "commands": behaviour.commands(trace),
            "company": behaviour.company(trace, profile.world.body.radius,
                                         profile.world.body.ir_range),
            "rules": rules_in_situations(arena, trace, final, random),
            "learning": learning_summary(folder / "run")}
    mean_maps = {k: np.mean(v, axis=0) for k, v in maps.items()}
    result = {"scenario": scenario.name, "profile": profile.name,
              "values_hash": profile.values_hash(), "seeds": list(seeds), "ticks": ticks,
              "robots": trace.xy.shape[1], "area_shares": arena.free_area_shares(),
              "routes": optimum_legs(arena.targets.tolist(), arena.rects.tolist(),
                                     arena.radius, arena.capture_radius),
              "light": light_probe(arena, profile.world.body),
              "per_seed": per_seed}
    np.savez_compressed(out / "occupancy.npz", **{k.replace(" ", "_"): v
                                                  for k, v in mean_maps.items()})
    draw_occupancy(out / "occupancy.png", arena, mean_maps, scenario.name, profile.name,
                   len(seeds), ticks)
    return result


def draw_occupancy(path: Path, arena: Arena, maps: dict[str, np.ndarray], scenario: str,
                   profile: str, seeds: int, ticks: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Circle, Rectangle

    names = ["all", "first quarter", "last quarter"]
    aspect = arena.height / arena.width
    fig, axes = plt.subplots(len(names), 1, figsize=(7.5, 1.0 + 7.5 * aspect * len(names)))
    vmax = max(float(m.max()) for m in maps.values())
    vmin = vmax * 1e-3
    for ax, name in zip(axes, names):
        m = np.where(maps[name] > 0, maps[name], np.nan)
        im = ax.imshow(m, origin="lower", extent=(0, m.shape[1] * CELL, 0, m.shape[0] * CELL),
                       cmap="viridis", norm=LogNorm(vmin=vmin, vmax=vmax), interpolation="none")
        for x0, y0, x1, y1 in arena.rects:
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color="black"))
        for k, (tx, ty) in enumerate(arena.targets):
            ax.add_patch(Circle((tx, ty), arena.capture_radius, fill=False, color="red", lw=1.2))
            ax.text(tx, ty, f"T{k + 1}", color="red", ha="center", va="center", fontsize=9)
        ax.set_xlim(0, arena.width)
        ax.set_ylim(0, arena.height)
        ax.set_aspect("equal")
        ax.set_title(f"{name} of the run", fontsize=9)
        fig.colorbar(im, ax=ax, fraction=0.025, pad=0.01, label="share of robot-ticks per cell")
    fig.suptitle(f"{scenario}, profile {profile}: robot centres, {CELL:g} d.u. cells "
                 f"(pheromone off, mean of {seeds} seeds, {ticks} ticks)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog=PROG, description=__doc__,
               formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--profile", default="default", help="NAME or FILE (default %(default)s)")
    p.add_argument("--scenario", default="fig6a", help="NAME or FILE (default %(default)s)")
    p.add_argument("--seeds", default="1-5", help="e.g. 1-5 or 1,2,3 (100-299 are reserved; "
                   "default %(default)s)")
    p.add_argument("--ticks", type=int, default=None, help="default: the scenario's")
    p.add_argument("--robots", type=int, default=None, help="default: the scenario's")
    p.add_argument("--override", action="append", default=[], metavar="TABLE.KEY=VALUE",
                   help="a profile value for a variant (repeatable): brain.*, body.*, world.*")
    p.add_argument("--jobs", type=int, default=1, help="seeds at a time (default 1)")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    try:
        seeds = values.seed_list(args.seeds, "--seeds")
        overrides = overrides_dict(args.override)
        if "pheromone" in overrides:
            raise ValueError("--override pheromone.*: the probe runs the pheromone-off arm only")
        profile = build_profile(args.profile, overrides)
        scenario = load_scenario(args.scenario)
    except (ValueError, ProfileError, ScenarioError) as exc:
        p.error(str(exc))
    ticks = args.ticks or scenario.ticks
    robots = args.robots or scenario.robots
    if ticks < 8 or robots < 1 or args.jobs < 1:
        p.error("--ticks needs at least 8, --robots and --jobs at least 1")
    args.out.mkdir(parents=True, exist_ok=True)
    jobs = [Job(args.scenario, s, ticks, robots, args.profile, overrides, args.out)
            for s in seeds]
    started = time.perf_counter()
    done: Iterator[tuple[int, float, bool]]
    if args.jobs == 1:
        done = map(run_seed, jobs)
    else:
        pool = ProcessPoolExecutor(max_workers=args.jobs)
        done = pool.map(run_seed, jobs)
    for seed, seconds, ran in done:
        print(f"seed {seed}: " + (f"ran in {seconds:.0f} s" if ran else "on disk"),
              file=sys.stderr)
    if args.jobs > 1:
        pool.shutdown()
    result = analyse(args.out, scenario, profile, seeds, ticks)
    command = PROG + " " + " ".join(
        a if " " not in a else repr(a) for a in (argv if argv is not None else sys.argv[1:]))
    (args.out / "probe.json").write_text(json.dumps(result, indent=1, default=float) + "\n")
    (args.out / "findings.md").write_text(report(result, command) + "\n")
    print(f"wrote {args.out / 'findings.md'}, probe.json, occupancy.png "
          f"({time.perf_counter() - started:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
