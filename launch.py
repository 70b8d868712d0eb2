#!/usr/bin/env python3
"""Run an antnav swarm: ``python launch.py --robots 5`` (see ``--help``)."""

import sys

from antnav.base.console import run_main
from antnav.launcher.command_line import main

if __name__ == "__main__":
    sys.exit(run_main(main, "launch"))
