"""A swarm you can step: the world, the pheromone field and every robot's brain in one process.

    swarm = antnav.Swarm(scenario="fig6b", robots=3, seed=1)
    swarm.step(1000)                      # 1,000 ticks
    swarm.tick, swarm.totals, swarm.robots, swarm.field
    run = swarm.run(2000)                 # on to tick 2,000: the run of 2,000 ticks

This loop is antnav's in-process run: ``antnav.run``, ``launch.py --inprocess``, the
experiments and the probes all step it; what each needs besides (progress, the rule bases at
the quarters of a run, traces) it takes through :meth:`Swarm.observe`. A tick does what the
distributed run does, in the same order where order matters: the world's senses, each
brain's observe / pheromone read / deposits / decide, the world's step. The field's tick
semantics make the order of reads and deposits within a tick irrelevant, so the same seed
gives the same results as the distributed run.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from antnav.base import values
from antnav.base.protocol import Act, Kind, Sense, SenseReading
from antnav.base.settings import DEFAULT, Profile
from antnav.base.settings.brain_config import BodyInfo
from antnav.pheromone.field import PheromoneField
from antnav.robot import rulebase
from antnav.robot.brain import Ablation, Brain, Learning, ablation, learning_mode
from antnav.robot.controller import Brains, Controlled, factories
from antnav.robot.rulebase import RuleBase
from antnav.robot.rules import JointCompetition, joint_winners
from antnav.world import results
from antnav.world.scenario import Scenario
from antnav.world.sim import World

from .run_inputs import RunInputs, resolve_inputs
from .runs import (
    FieldMap,
    Run,
    draw_field_png,
    events_table,
    robots_table,
    series_table,
    trails_table,
)
from .tables import Table, html_pairs

Observer = Callable[["Swarm"], None]


class Swarm:
    """A swarm of learning robots in one process, stepped tick by tick.

    ``scenario``: a built-in name (fig4, fig6a, fig6b), a scenario file or a
    :class:`~antnav.world.scenario.Scenario`; ``robots``: default the scenario's; ``seed``: an
    integer >= 0; ``pheromone``: True/False or "on"/"off"; ``profile``: a built-in name, a
    profile file or a :class:`~antnav.base.settings.Profile`; ``ticks``: the run's length
    (default the scenario's iterations), which places the rule-base snapshots at its quarters
    and is what :meth:`run` runs to; ``every``: keep the series (each robot's state every
    ``every`` ticks, :attr:`series`; 0: none); ``learning``: how the rules change on events
    (:attr:`learning` holds it by name, a string: "frozen" is a control, not falsy): True
    ("learn", the paper's system); the controls for the same robots, seed and first rules:
    False ("frozen": every rule base stays the random one it starts with), "random" (each of
    the robot's own events rewrites the rules the learner would replace there, with random
    content and no breeding; monotony keeps its choice of the worst rules that acted) and
    "random-slots" (as many rules, drawn at random: no selection at all). summary.json
    records a control as ``"learning"``: false, "random" or "random-slots"; a learning run's
    summary has no such key. ``ablate``: one part of the
    pheromone mechanism switched off, to measure what carries its effect
    (:data:`antnav.robot.brain.ABLATIONS`: "repulsive-deposits", "attractive-deposits", "cr",
    "ca"; recorded in summary.json as ``"ablate"``). ``brains``: controllers of your own in
    place of the learning classifier system (:mod:`antnav.robot.controller`): a controller
    class or factory, called as ``factory(robot, seed, body)``, for every robot, or a mapping
    {robot id: factory} for some (the others run the LCS); summary.json records them under
    ``"controllers"`` (robot id: the controller's class), and a run of LCS robots only has no
    such key.

    Stepping 1,000 ticks and then 1,000 more gives exactly the run of 2,000."""

    def __init__(self, scenario: str | Path | Scenario = "fig4", robots: int | None = None,
                 seed: int = 1, pheromone: bool | str = True,
                 profile: str | Path | Profile = DEFAULT, *, ticks: int | None = None,
                 every: int = 0, learning: bool | Learning = True,
                 ablate: Ablation = "", brains: Brains = None) -> None:
        self._build(resolve_inputs(scenario=scenario, profile=profile, robots=robots,
                                   ticks=ticks, seed=seed, pheromone=pheromone, every=every),
                    learning_mode(learning), ablation(ablate), brains)

    @classmethod
    def of(cls, inputs: RunInputs, *, learning: bool | Learning = True,
           ablate: Ablation = "", brains: Brains = None) -> Swarm:
        """The swarm of inputs resolved already (``antnav.run_inputs.resolve_inputs``, as the
        launcher's plan holds them)."""
        swarm = cls.__new__(cls)
        swarm._build(inputs, learning_mode(learning), ablation(ablate), brains)
        return swarm

    def _build(self, inputs: RunInputs, learning: Learning, ablate: Ablation = "",
               brains: Brains = None) -> None:
        self.scenario, self.profile = inputs.scenario, inputs.profile
        self.seed, self.pheromone, self.robot_count = inputs.seed, inputs.pheromone, inputs.robots
        self.ticks, self.every, self.learning = inputs.ticks, inputs.every, learning
        # Without pheromone there is no mechanism to ablate: the run is the plain off run.
        self.ablate: Ablation = ablate if self.pheromone else ""
        p = self.profile
        # copyable: copy.deepcopy and pickle of a swarm make the same world again, which goes
        # on as this one (its physics log: 16 bytes per robot and tick).
        self.world = World(self.scenario, p.world, seed=self.seed, series_every=self.every,
                           copyable=True)
        #: The pheromone field (the core the store process serves), stepped here.
        self.pheromone_field = PheromoneField(self.scenario.width, self.scenario.height, p.field)
        body = BodyInfo.from_wire(self.world.info()["body"])
        own = factories(brains, self.robot_count)
        #: The robots running the learning classifier system, by id.
        self.brains: dict[int, Brain] = {}
        #: The robots running a controller of their own (``brains=``), by id, each behind
        #: the checks of :class:`~antnav.robot.controller.Controlled`.
        self.controllers: dict[int, Controlled] = {}
        for rid in range(self.robot_count):
            self.world.add_robot(rid)
            if rid in own:
                self.controllers[rid] = Controlled(own[rid](rid, self.seed, body), rid, body,
                                                   pheromone=self.pheromone)
            else:
                self.brains[rid] = Brain(rid, self.seed, p.brain, body,
                                         pheromone=self.pheromone, learning=self.learning,
                                         ablate=self.ablate)
        # Every brain's competition in one compiled call; the same winners as each brain's own
        # decide() (robot.rules.JointCompetition), which the distributed robots run. Robots
        # with a controller of their own are called one by one.
        self._order = list(self.brains)
        self._all = list(range(self.robot_count))
        self._lcs_rows = np.array([i for i, rid in enumerate(self._all) if rid in self.brains],
                                  dtype=np.intp)
        self._competition = JointCompetition([self.brains[rid].rules for rid in self._order])
        self._snapshots = set(rulebase.snapshot_ticks(self.ticks))
        self._observers: list[tuple[int, Observer]] = []
        #: Every robot's rules at the quarters of the run (those reached), for the direct test
        #: of learning (antnav.experiments.learning).
        self.rule_bases: list[RuleBase] = []
        # This tick's senses (after step(): the last tick's), and the pheromone readings they
        # are to carry, put in them when they are looked at (senses).
        self._senses: dict[int, Sense] = {}
        self._sense_readings: tuple[list[Kind], list[int]] | None = None
        #: This tick's commands (after :meth:`step`: the last tick's), for observers that
        #: trace a run.
        self.acts: dict[int, Act] = {}
        self._readings = (np.zeros((0, 0), np.int64), np.zeros((0, 0), np.int64))
        self.wall_time_s = 0.0
        self._stopped = False  # should_stop ended a run early

    # -- stepping ---------------------------------------------------------------------

    @property
    def tick(self) -> int:
        """Ticks done so far."""
        return self.world.tick

    @property
    def complete(self) -> bool:
        """Whether the run has reached its length (and was not stopped early)."""
        return not self._stopped and self.world.tick >= self.ticks

    def observe(self, observer: Observer, every: int = 1) -> Swarm:
        """Call ``observer(swarm)`` after every ``every``-th tick (tick % every == 0)."""
        self._observers.append((values.integer("every", every, minimum=1), observer))
        return self

    def step(self, n: int = 1) -> Swarm:
        """Advance ``n`` ticks."""
        n = values.integer("n", n, minimum=0)
        started = time.perf_counter()
        try:
            for _ in range(n):
                self._tick()
        finally:
            self.wall_time_s += time.perf_counter() - started
        return self

    def run(self, ticks: int | None = None, *,
            should_stop: Callable[[], bool] | None = None) -> Run:
        """Step until tick ``ticks`` (default: the run's length) and return the run so far
        (:meth:`result`). ``should_stop()``, asked before each tick, ends it early (the
        run is then not complete)."""
        until = self.ticks if ticks is None else values.integer("ticks", ticks, minimum=0)
        started = time.perf_counter()
        try:
            while self.world.tick < until:
                if should_stop is not None and should_stop():
                    self._stopped = True
                    break
                self._tick()
        finally:
            self.wall_time_s += time.perf_counter() - started
        return self.result()

    def _tick(self) -> None:
        if self.controllers:
            self._mixed_tick()
            return
        world, field, brains = self.world, self.pheromone_field, self.brains
        senses = world.senses()
        deciding = [brains[rid] for rid in senses]
        for brain, sense in zip(deciding, senses.values()):
            for batch in brain.observe(sense):
                field.deposit(batch.tick, batch.robot, batch.seq, batch.kind, batch.points)
        if self.pheromone:
            # Every robot's reading at once, after every deposit of the tick: a read for tick
            # t sees only the deposits of earlier ticks, as each robot's own read would.
            tick = world.tick
            xs, ys = world.sensed_positions()
            kinds, concentrations = field.read_list(xs, ys, tick)
            factors = [brain.concentration_factors(kind, concentration)
                       for brain, kind, concentration in zip(deciding, kinds, concentrations)]
            # the readings under the robots, for the world's diagnostics
            world.note_readings(dict(zip(senses, concentrations)))
            self._sense_readings = (kinds, concentrations)
        else:
            factors = [brain.pheromone_factors(None) for brain in deciding]
        acts = {}
        ir, light = self._readings = world.readings()
        if deciding:
            cr, ca = [f[0] for f in factors], [f[1] for f in factors]
            if list(senses) == self._order:
                # The readings straight from the world's arrays: each brain's
                # competition_inputs, with no list in between.
                winners = self._competition.winners_of_readings(ir, light, cr, ca)
            else:
                rows = [brain.competition_inputs()[0] for brain in deciding]
                winners = joint_winners([b.rules for b in deciding], rows, cr, ca)
            for brain, winner in zip(deciding, winners):
                acts[brain.robot] = brain.act_on(winner)
        self._senses, self.acts = senses, acts
        world.step(acts)
        self._after_step()

    def _mixed_tick(self) -> None:
        """A tick with controllers of your own: as :meth:`_tick`, the LCS brains' competition
        still in one call, each other controller called in turn."""
        world, field, brains, users = (self.world, self.pheromone_field, self.brains,
                                       self.controllers)
        senses = world.senses()
        for rid, sense in senses.items():
            agent: Brain | Controlled = brains[rid] if rid in brains else users[rid]
            for batch in agent.observe(sense):
                field.deposit(batch.tick, batch.robot, batch.seq, batch.kind, batch.points)
        lcs = [brains[rid] for rid in senses if rid in brains]
        readings: dict[int, SenseReading | None] = dict.fromkeys(senses)
        if self.pheromone:
            xs, ys = world.sensed_positions()
            kinds, concentrations = field.read_list(xs, ys, world.tick)
            world.note_readings(dict(zip(senses, concentrations)))
            self._sense_readings = (kinds, concentrations)
            readings = {rid: SenseReading(kind=kind, concentration=concentration)
                        for rid, kind, concentration in zip(senses, kinds, concentrations)}
            factors = [brains[rid].concentration_factors(r.kind, r.concentration)
                       for rid, r in readings.items() if rid in brains and r is not None]
        else:
            factors = [brain.pheromone_factors(None) for brain in lcs]
        ir, light = self._readings = world.readings()
        winners: dict[int, int] = {}
        if lcs:
            cr, ca = [f[0] for f in factors], [f[1] for f in factors]
            if list(senses) == self._all:
                rows = self._lcs_rows
                found = self._competition.winners_of_readings(ir[rows], light[rows], cr, ca)
            else:
                found = joint_winners([b.rules for b in lcs],
                                      [b.competition_inputs()[0] for b in lcs], cr, ca)
            winners = {b.robot: w for b, w in zip(lcs, found)}
        acts = {rid: brains[rid].act_on(winners[rid]) if rid in brains
                else users[rid].decide(readings[rid]) for rid in senses}
        self._senses, self.acts = senses, acts
        world.step(acts)
        self._after_step()

    def _after_step(self) -> None:
        world, brains = self.world, self.brains
        tick = world.tick
        if tick in self._snapshots:
            self.rule_bases += [RuleBase.of(rid, tick, b.rules) for rid, b in brains.items()]
        for every, observer in self._observers:
            if tick % every == 0:
                observer(self)

    @property
    def senses(self) -> dict[int, Sense]:
        """This tick's senses (after :meth:`step`: the last tick's), by robot, for observers
        that trace a run. With pheromone, each one's ``reading`` is the pheromone under its
        robot that tick, as a distributed world sends it (the store's batched read); without,
        it has none (UNSET), as there."""
        if self._sense_readings is not None:
            # Put in when looked at: a run that nobody watches does not pay for them.
            for sense, kind, concentration in zip(self._senses.values(), *self._sense_readings):
                sense.reading = SenseReading(kind=kind, concentration=concentration)
            self._sense_readings = None
        return self._senses

    @property
    def inputs(self) -> list[list[int]]:
        """The last tick's competition inputs, a row (eo, ea) per robot in id order (after
        :meth:`step`), as each brain's :meth:`~antnav.robot.brain.Brain.competition_inputs`."""
        ir, light = self._readings
        config = self.profile.brain
        return np.concatenate((ir[:, :config.ro_genes], light[:, :config.ra_genes]),
                              axis=1).tolist()

    # -- what it holds now ------------------------------------------------------------

    @property
    def totals(self) -> dict[str, Any]:
        """The swarm's counters so far (collisions, captures, monotony, intact trails, ...)."""
        return self.world.totals()

    @property
    def robots(self) -> Table:
        """Each robot now: pose, speed, current target and its counters (a row a robot)."""
        stats = self.world.all_stats()
        rows = [(r["robot"], r["x"], r["y"], r["heading"], r["speed"], r["target"],
                 stats[r["robot"]].collisions, stats[r["robot"]].captures,
                 stats[r["robot"]].monotony, stats[r["robot"]].intact_trails)
                for r in self.world.snapshot()]
        return Table.from_rows(NOW_COLUMNS, rows, NOW_TYPES)

    @property
    def field(self) -> FieldMap:
        """The pheromone field now (a copy, as the reads of the next tick see it)."""
        return _field_map(self)

    @property
    def series(self) -> Table | None:
        """Each robot's state every ``every`` ticks so far and now, at the last tick stepped
        (see :attr:`Run.series`: :meth:`result`'s series); None without ``every``. The row of
        now is not kept: stepping on, the series has the straight run's rows."""
        return series_table(self.world.series_rows()) if self.every else None

    def result(self) -> Run:
        """The run so far as a :class:`~antnav.runs.Run`, in memory (``out`` is None): what
        ``launch.py --inprocess`` would write after this many ticks."""
        # As summary.json holds it (lists, not tuples): the same dict a loaded run has.
        summary = json.loads(json.dumps(self.summary()))
        return Run(summary, robots_table(summary), events_table(self.world.event_log),
                   trails_table(self.world.trail_log), _field_map(self), None, self.scenario,
                   self.series)

    def summary(self) -> dict[str, Any]:
        """summary.json of the run so far: its counters, the profile's every value, and how
        it ran."""
        every = self.world.series_every
        return results.summary(self.world, ticks_requested=self.ticks,
                               pheromone=self.pheromone, run_config=self.profile.run_config(),
                               wall_time_s=self.wall_time_s, mode="inprocess",
                               complete=self.complete,
                               extra={"rejections": {}, "timing": "lockstep",
                                      **({"series_every": every} if every else {}),
                                      # only a control says so: learning runs keep the
                                      # summary they always had
                                      **_control_record(self.learning),
                                      **({"ablate": self.ablate} if self.ablate else {}),
                                      # only robots with a controller of their own: LCS runs
                                      # keep the summary they always had
                                      **({"controllers": {str(rid): c.name for rid, c
                                                          in self.controllers.items()}}
                                         if self.controllers else {})})

    def write(self, out: str | Path, *, render: bool = True) -> Path:
        """The run so far in folder ``out``, as ``launch.py --inprocess`` writes it:
        summary.json, events.csv, trails.csv, series.csv (with ``every``),
        pheromone_field.json, rules.npz and, with ``render``, pheromone.png."""
        out = Path(out)
        summary = self.summary()
        results.write_field(out, self._field_doc())
        rulebase.save(out / rulebase.RULES_FILE, self.rule_bases)
        results.write_results(out, summary, self.world)
        if render:
            draw_field_png(out, self.scenario)
        return out

    def _field_doc(self) -> dict[str, Any]:
        """pheromone_field.json of the field now."""
        config = self.pheromone_field.config
        kinds, conc = self.pheromone_field.snapshot(commit=False)  # a look: the run may go on
        return {"cell": config.cell_size, "width": self.scenario.width,
                "height": self.scenario.height, "rows": kinds.shape[0], "cols": kinds.shape[1],
                "sigma_max": config.sigma_max, "kinds": kinds.tobytes(),
                "conc": conc.tobytes()}

    def __repr__(self) -> str:
        return (f"Swarm(scenario={self.scenario.name!r}, robots={self.robot_count}, "
                f"seed={self.seed}, pheromone={self.pheromone}, profile={self.profile.name!r}, "
                f"tick={self.tick} of {self.ticks})")


    def _repr_html_(self) -> str:
        """The swarm in a notebook: what it runs, how far it is, its totals and robots now."""
        what = {"scenario": self.scenario.name, "robots": self.robot_count,
                "tick": f"{self.tick} of {self.ticks}", "seed": self.seed,
                "pheromone": "on" if self.pheromone else "off", "profile": self.profile.name,
                "learning": self.learning}
        totals = {k: v for k, v in self.totals.items() if not isinstance(v, dict | list)}
        return (f"<div><strong>antnav.Swarm</strong>{html_pairs(what)}"
                f"<div>totals</div>{html_pairs(totals)}"
                f"<div>robots</div>{self.robots.html(limit=5)}</div>")


NOW_COLUMNS = ("robot", "x", "y", "heading", "speed", "target", "collisions", "captures",
               "monotony", "intact_trails")
NOW_TYPES = (int, float, float, float, float, int, int, int, int, int)


def _field_map(swarm: Swarm) -> FieldMap:
    kinds, conc = swarm.pheromone_field.snapshot(commit=False)  # a look: the run may go on
    config = swarm.pheromone_field.config
    return FieldMap(kinds.copy(), conc.copy(), float(config.cell_size),
                    float(swarm.scenario.width), float(swarm.scenario.height),
                    int(config.sigma_max))


__all__ = ["Swarm"]


def _control_record(learning: Learning) -> dict[str, bool | str]:
    """summary.json's ``learning`` key: absent for a learning run, false when frozen (as it
    always was), the control's name otherwise."""
    if learning == "learn":
        return {}
    return {"learning": False if learning == "frozen" else learning}
