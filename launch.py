#!/usr/bin/env python3
"""Run an antnav swarm: ``python launch.py --robots 5`` (see ``--help``)."""

import sys

from launcher.cli import main

if __name__ == "__main__":
    sys.exit(main())
