"""The same components in one process, without Zenoh: for fast batch work.

The loop performs exactly what the distributed run does, in the same order
where order matters: the world's senses, each brain's observe / pheromone read
/ deposits / decide, the world's step. The pheromone field's tick semantics
make the order of reads and deposits within a tick irrelevant, so this gives
the same results as the distributed run for the same seed.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from antnav.base.protocol import PheromoneReading
from antnav.pheromone.config import FieldConfig
from antnav.pheromone.field import PheromoneField
from antnav.robot import rulebase
from antnav.robot.brain import Brain
from antnav.robot.config import BodyInfo, BrainConfig
from antnav.robot.rulebase import RuleBase
from antnav.robot.rules import JointCompetition, joint_winners
from antnav.world.config import WorldConfig
from antnav.world.scenario import Scenario
from antnav.world.sim import World

ProgressFn = Callable[[int, float, dict], None]


@dataclass
class InProcessRun:
    world: World
    field: PheromoneField
    brains: dict[int, Brain]
    brain_config: BrainConfig
    wall_time_s: float
    complete: bool
    # Every robot's rules at rulebase.snapshot_ticks(ticks) (those reached), for the direct
    # test of learning (antnav.experiments.learning).
    rule_bases: list[RuleBase]


def run_inprocess(scenario: Scenario, robots: int, ticks: int, seed: int, pheromone: bool,
                  world_config: WorldConfig = WorldConfig(),
                  brain_config: BrainConfig = BrainConfig(),
                  field_config: FieldConfig = FieldConfig(),
                  progress: ProgressFn | None = None,
                  should_stop: Callable[[], bool] = lambda: False) -> InProcessRun:
    """``robots`` brains, the world and the field, stepped ``ticks`` times. The configs
    default to the ``default`` profile's (a bare config class is its values); give a
    profile's ``world``, ``brain`` and ``field`` for another (antnav.runconfig)."""
    world = World(scenario, world_config, seed=seed)
    field = PheromoneField(scenario.width, scenario.height, field_config)
    body = BodyInfo.from_wire(world.info()["body"])
    brains = {}
    for rid in range(robots):
        world.add_robot(rid)
        brains[rid] = Brain(rid, seed, brain_config, body, pheromone=pheromone)
    status_every = world_config.status_every
    # Every brain's competition in one compiled call; the same winners as each brain's own
    # decide() (robot.rules.JointCompetition), which the distributed robots run.
    order = list(brains)
    competition = JointCompetition([brains[rid].rules for rid in order])
    snapshots = set(rulebase.snapshot_ticks(ticks))
    rule_bases: list[RuleBase] = []
    started = time.perf_counter()
    complete = True
    while world.tick < ticks:
        if should_stop():
            complete = False
            break
        inputs, crs, cas, deciding = [], [], [], []
        concentrations = {}  # the readings under the robots, for the world's diagnostics
        for rid, sense in world.senses().items():
            brain = brains[rid]
            for batch in brain.observe(sense):
                field.deposit(batch.tick, batch.robot, batch.seq, batch.kind, batch.points)
            reading = None
            if pheromone:
                kind, concentration = field.read(sense.x, sense.y, sense.tick)
                reading = PheromoneReading(sense.tick, kind, concentration)
                concentrations[rid] = concentration
            x, cr, ca = brain.competition_inputs(reading)
            inputs.append(x)
            crs.append(cr)
            cas.append(ca)
            deciding.append(brain)
        if concentrations:
            world.note_readings(concentrations)
        acts = {}
        if deciding:
            if [b.robot for b in deciding] == order:
                winners = competition.winners(inputs, crs, cas)
            else:
                winners = joint_winners([b.rules for b in deciding], inputs, crs, cas)
            for brain, winner in zip(deciding, winners):
                acts[brain.robot] = brain.act_on(winner)
        world.step(acts)
        if world.tick in snapshots:
            rule_bases += [RuleBase.of(rid, world.tick, b.rules) for rid, b in brains.items()]
        if progress is not None and world.tick % status_every == 0:
            elapsed = time.perf_counter() - started
            progress(world.tick, world.tick / elapsed if elapsed > 0 else 0.0, world.totals())
    return InProcessRun(world, field, brains, brain_config, time.perf_counter() - started,
                        complete, rule_bases)
