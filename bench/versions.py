"""Two checkouts of antnav, in-process speed, alternating runs: a fair A/B on a noisy machine.

    git worktree add /tmp/antnav-old <commit>      # or any copy of an older version
    python bench/versions.py /tmp/antnav-old . --robots 5 --ticks 3000 --runs 9

A checkout with a top-level base/settings/ is installed under the name antnav (its folders
mapped there), so it runs with the interpreter of an environment it is installed in: ``--python-new
venv/bin/python`` (and ``--python-old`` likewise for a second such checkout).

Each run is a fresh process timing an in-process run (set-up excluded) on fig4, seed 1, with
the same profile's values in both checkouts (``--profile``, default ``default``; a checkout
from before profiles has only its dataclass defaults: ``--profile legacy``); runs
of the two versions alternate, so load that drifts hits both alike. Prints the medians.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

_RUN = """
import json, os, sys
# python -c runs in the checkout (cwd), whose folders come first on sys.path.
try:  # a checkout whose swarm steps itself
    from antnav.base.settings import load_profile
    from antnav.swarm import Swarm
    from antnav.world.scenario import load_scenario
except ImportError:
    Swarm = None
    if os.path.isdir(os.path.join(sys.argv[1], "base", "settings")):  # base/ at the root
        from antnav.base.settings import load_profile
        from antnav.launcher.inprocess import run_inprocess
        from antnav.world.scenario import load_scenario
    else:
        try:
            from antnav.launcher.inprocess import run_inprocess
        except ImportError:  # a checkout from before the launcher moved into antnav/
            from launcher.inprocess import run_inprocess
        from world.scenario import load_scenario
        try:
            from antnav.runconfig import load_profile
        except ImportError:  # before antnav.runconfig
            try:
                from antnav.profiles import load_profile
            except ImportError:  # before profiles: the dataclass defaults are legacy's
                load_profile = None
robots, ticks, profile = int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
if load_profile is None:
    if profile != "legacy":
        sys.exit(f"{sys.argv[1]} has no profiles: only --profile legacy runs there")
    configs = ()
else:
    p = load_profile(profile)
    configs = (p.world, p.brain, p.field)
if Swarm is not None:
    run = Swarm(load_scenario("fig4"), robots, 1, True, p, ticks=ticks)
    run.run()
else:
    run = run_inprocess(load_scenario("fig4"), robots, ticks, 1, True, *configs)
print(json.dumps(ticks / run.wall_time_s))
"""


def ticks_per_s(python: str, root: Path, robots: int, ticks: int, profile: str) -> float:
    done = subprocess.run([python, "-c", _RUN, str(root), str(robots), str(ticks),
                           profile], capture_output=True, text=True, cwd=root)
    if done.returncode != 0:
        sys.exit(f"error: {root}: {done.stderr.strip().splitlines()[-1]}")
    return float(json.loads(done.stdout))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python bench/versions.py", description=__doc__.split("\n")[0])
    p.add_argument("old", type=Path, help="checkout A (e.g. the version before a change)")
    p.add_argument("new", type=Path, help="checkout B")
    p.add_argument("--robots", type=int, default=5)
    p.add_argument("--ticks", type=int, default=3000)
    p.add_argument("--runs", type=int, default=9, help="runs of each version (default 9)")
    p.add_argument("--profile", default="default", metavar="NAME|FILE",
                   help="the values both versions run (default %(default)s)")
    p.add_argument("--python-old", default=sys.executable, metavar="PYTHON",
                   help="the interpreter for checkout A (default: this one); a checkout with a "
                        "top-level base/ installs its folders under antnav, so each needs the "
                        "interpreter of an environment it is installed in")
    p.add_argument("--python-new", default=sys.executable, metavar="PYTHON",
                   help="the interpreter for checkout B (default: this one)")
    args = p.parse_args(argv)
    pythons = {args.old: args.python_old, args.new: args.python_new}
    for root in (args.old, args.new):
        if not any((root / f).is_file() for f in ("antnav/swarm.py", "antnav/launcher/inprocess.py",
                                                  "launcher/inprocess.py")):
            p.error(f"{root} is not an antnav checkout")
    samples: dict[Path, list[float]] = {args.old: [], args.new: []}
    for _ in range(args.runs):
        for root, values in samples.items():
            values.append(ticks_per_s(pythons[root], root.resolve(), args.robots, args.ticks,
                                      str(Path(args.profile).resolve())
                                      if Path(args.profile).is_file() else args.profile))
    for root, values in samples.items():
        median = statistics.median(values)
        print(f"{root}: median {median:,.0f} ticks/s = {median * args.robots:,.0f} robot-steps/s "
              f"({args.robots} robots, profile {args.profile}; "
              f"samples {', '.join(f'{v:.0f}' for v in values)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
