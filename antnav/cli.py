"""``antnav``: one command for every process and tool, beside ``python launch.py``.

    antnav run --robots 5                 # = python launch.py --robots 5
    antnav world|pheromone|robot ...      # = python -m antnav.world|pheromone|robot ...
    antnav experiments reproduce all      # = python -m antnav.experiments ...
    antnav view --replay run.mcap         # = python -m antnav.viewer ...
    antnav bridge ...                     # = python -m antnav.bridge ...

Each subcommand hands the rest of the line to that program's own ``main``, so its options,
help and exit codes are exactly those of the ``python -m`` form. A program's module is
imported only when its subcommand runs: ``antnav robot`` never loads the world's kernels.
"""

from __future__ import annotations

import importlib
import sys

from antnav.base.console import run_main

# subcommand -> (module holding main(argv), the name errors carry, one line of help)
SUBCOMMANDS: dict[str, tuple[str, str, str]] = {
    "run": ("antnav.launcher.command_line", "launch", "start a swarm (python launch.py)"),
    "world": ("antnav.world.__main__", "world", "a world server (python -m antnav.world)"),
    "pheromone": ("antnav.pheromone.__main__", "pheromone",
                  "a pheromone store (python -m antnav.pheromone)"),
    "robot": ("antnav.robot.__main__", "robot",
              "one robot, attaching to a world (python -m antnav.robot)"),
    "experiments": ("antnav.experiments.__main__", "experiments",
                    "the paper's experiments and calibration (python -m antnav.experiments)"),
    "view": ("antnav.viewer.__main__", "viewer",
             "watch, record or replay a run (python -m antnav.viewer)"),
    "bridge": ("antnav.bridge.__main__", "bridge",
               "bridge a brain to a body, for hardware in the loop (python -m antnav.bridge)"),
}


def usage() -> str:
    width = max(map(len, SUBCOMMANDS))
    lines = [f"  {name:<{width}}  {text}" for name, (_, _, text) in SUBCOMMANDS.items()]
    return ("usage: antnav SUBCOMMAND [options]   (antnav SUBCOMMAND --help for its options)\n\n"
            "subcommands:\n" + "\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else list(argv)
    if not args or args[0] in ("-h", "--help"):
        sys.stdout.write(usage())
        return 0 if args else 2
    name, rest = args[0], args[1:]
    if name not in SUBCOMMANDS:
        sys.stderr.write(f"error: antnav: unknown subcommand {name!r}\n{usage()}")
        return 2
    module, prog, _ = SUBCOMMANDS[name]
    program = importlib.import_module(module)
    if name == "run":  # the one program that is not python -m antnav.NAME: say what was typed
        return run_main(lambda: program.main(rest, prog="antnav run"), prog)
    return run_main(lambda: program.main(rest), prog)


if __name__ == "__main__":
    sys.exit(main())
