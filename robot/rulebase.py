"""Rule bases taken over a run: what the direct test of learning puts through its trials.

A run keeps every robot's rules at a few fractions of its length and at its end
(``rules.npz`` in the run's folder, from the in-process runner; a distributed robot writes the
same snapshots beside its checkpoint, ``rules/robot-N.tick-T.json``). The test
(:mod:`antnav.experiments.learning`) freezes each one and compares it with the random rule
base the same robot started from.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from antnav.base.settings.brain_config import BodyInfo, BrainConfig

from .rules import RulePopulation

RULES_FILE = "rules.npz"
# chosen: a rule base at each quarter of the run (the last one is the end of the run), enough
# for a curve of test captures against the tick the rules were taken at.
SNAPSHOT_FRACTIONS = (0.25, 0.5, 0.75, 1.0)
_SNAPSHOT_NAME = re.compile(r"robot-(\d+)\.tick-(\d+)\.json")


@dataclass(frozen=True)
class RuleBase:
    """One robot's rules at the start of ``tick`` (after observing ticks 0 .. tick - 1)."""

    robot: int
    tick: int
    ro: np.ndarray  # (P, 6)
    ra: np.ndarray  # (P, 8)
    rd: np.ndarray  # (P, 9) bits
    rv: np.ndarray  # (P, 5) bits

    @classmethod
    def of(cls, robot: int, tick: int, rules: RulePopulation) -> RuleBase:
        return cls(robot, tick, rules.ro.astype(np.int16), rules.ra.astype(np.int16),
                   rules.rd.copy(), rules.rv.copy())

    def population(self, config: BrainConfig, body: BodyInfo) -> RulePopulation:
        """These rules as a population of ``config`` and ``body`` (its competition's
        normalisers), for competitions outside a run."""
        rules = RulePopulation(config, body, np.random.default_rng(0))  # every rule replaced
        rules.set_rules(self.ro, self.ra, self.rd, self.rv)
        return rules

    @classmethod
    def from_state(cls, robot: int, tick: int, state: dict) -> RuleBase:
        """From :meth:`RulePopulation.state` (a robot checkpoint's ``brain.rules``)."""
        return cls(robot, tick, np.asarray(state["ro"], np.int16),
                   np.asarray(state["ra"], np.int16), np.asarray(state["rd"], np.int8),
                   np.asarray(state["rv"], np.int8))


def snapshot_ticks(ticks: int) -> list[int]:
    """The ticks at which a run of ``ticks`` ticks keeps its rule bases (ascending, > 0)."""
    return sorted({max(1, round(ticks * f)) for f in SNAPSHOT_FRACTIONS} | {ticks})


def save(path: Path, bases: list[RuleBase]) -> None:
    """All snapshots of a run in one compressed file (arrays stacked in list order)."""
    if not bases:
        return
    np.savez_compressed(
        path, robot=np.array([b.robot for b in bases], np.int64),
        tick=np.array([b.tick for b in bases], np.int64),
        ro=np.stack([b.ro for b in bases]), ra=np.stack([b.ra for b in bases]),
        rd=np.stack([b.rd for b in bases]), rv=np.stack([b.rv for b in bases]))


def load(path: Path) -> list[RuleBase]:
    with np.load(path) as f:
        return [RuleBase(int(r), int(t), ro, ra, rd, rv)
                for r, t, ro, ra, rd, rv in zip(f["robot"], f["tick"], f["ro"], f["ra"],
                                                f["rd"], f["rv"])]


SNAPSHOT_FOLDER = "rules"  # inside a robot's checkpoint folder


def save_snapshot(directory: Path, robot: int, tick: int, rules: RulePopulation) -> Path:
    """A distributed robot's snapshot at ``tick``, in the ``rules`` folder beside its
    checkpoint (apart from the checkpoints themselves, ``robot-N.json``)."""
    directory = directory / SNAPSHOT_FOLDER
    path = directory / f"robot-{robot}.tick-{tick}.json"
    directory.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"robot": robot, "tick": tick, "rules": rules.state()}))
    return path


def load_run(run_dir: Path) -> list[RuleBase]:
    """Every rule base a finished run kept, by (tick, robot): ``rules.npz`` of an in-process
    run, or the robots' snapshots (``robots/rules/robot-N.tick-T.json``) of a distributed
    one."""
    run_dir = Path(run_dir)
    if (run_dir / RULES_FILE).is_file():
        bases = load(run_dir / RULES_FILE)
    else:
        bases = []
        for path in sorted((run_dir / "robots" / SNAPSHOT_FOLDER).glob("robot-*.tick-*.json")):
            match = _SNAPSHOT_NAME.fullmatch(path.name)
            if match:
                doc = json.loads(path.read_text())
                bases.append(RuleBase.from_state(int(match[1]), int(match[2]), doc["rules"]))
    return sorted(bases, key=lambda b: (b.tick, b.robot))
