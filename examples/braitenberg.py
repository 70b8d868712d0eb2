"""A Braitenberg vehicle as an antnav controller: it turns towards the light of its current
target and away from obstacles, with no learning, and slows down near walls.

Run it in-process, every robot a Braitenberg vehicle (or some of them, beside the LCS):

    python examples/braitenberg.py --robots 2 --ticks 2000 --seed 300

or as its own robot process joining a world started apart (docs/API.md, "Your own
controller"):

    python launch.py --robots 0 --port 7447 --scenario fig6b
    python examples/braitenberg.py --connect tcp/127.0.0.1:7447
"""

from __future__ import annotations

import argparse
import sys

from antnav.base.protocol import Sense, SenseReading
from antnav.base.settings.brain_config import BodyInfo
from antnav.robot.controller import Command

# The sensors, as docs/PROTOCOL.md numbers them: 0 left (90°), 1 45° left, 2 10° left,
# 3 10° right, 4 45° right, 5 right (90°), 6 and 7 rear.
LEFT, RIGHT = (0, 1, 2), (3, 4, 5)
NEAR = 300  # an ir reading above this, ahead: slow down


class Braitenberg:
    """Light on the right turns it right (crossed excitation, Braitenberg's vehicle 2b,
    towards the source); an obstacle on the right turns it left (away). Turns are clockwise
    positive, within the body's ±max_turn."""

    def __init__(self, robot: int, seed: int, body: BodyInfo) -> None:
        self.robot, self.body = robot, body
        self.sense: Sense | None = None

    def observe(self, sense: Sense) -> list:
        self.sense = sense
        return []  # it leaves no pheromone

    def decide(self, reading: SenseReading | None) -> Command:
        s, body = self.sense, self.body
        assert s is not None
        light = (sum(s.light[i] for i in RIGHT) - sum(s.light[i] for i in LEFT)) / body.light_max
        ir = (sum(s.ir[i] for i in RIGHT) - sum(s.ir[i] for i in LEFT)) / body.ir_max
        turn = body.max_turn * (0.5 * light - 2.0 * ir)
        turn = max(-body.max_turn, min(body.max_turn, turn))
        ahead = max(s.ir[i] for i in (1, 2, 3, 4))
        return Command(turn=turn, speed_step=-1 if ahead > NEAR else 1)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--connect", action="append", default=None,
                   help="join the world at this Zenoh endpoint as one robot process")
    p.add_argument("--id", type=int, default=None, help="the robot id to take (--connect)")
    p.add_argument("--scenario", default="fig6b")
    p.add_argument("--robots", type=int, default=2)
    p.add_argument("--ticks", type=int, default=2000)
    p.add_argument("--seed", type=int, default=300)
    p.add_argument("--out", default=None, help="in-process: write the run's folder here")
    args = p.parse_args(argv)
    if args.connect:
        from antnav import serve

        return serve(Braitenberg, robot=args.id, connect=args.connect)
    import antnav

    swarm = antnav.Swarm(scenario=args.scenario, robots=args.robots, seed=args.seed,
                         ticks=args.ticks, brains=Braitenberg)
    swarm.run()
    if args.out:
        swarm.write(args.out)
    totals = swarm.totals
    print(f"{args.robots} Braitenberg robots, {args.ticks} ticks: {totals['captures']} "
          f"captures, {totals['collisions']} collisions")
    return 0


if __name__ == "__main__":
    sys.exit(main())
