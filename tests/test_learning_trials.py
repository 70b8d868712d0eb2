"""The direct test of learning: rule bases kept over a run, frozen, through fixed trials."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from antnav.base.settings import load_profile
from antnav.base.settings.brain_config import BodyInfo
from antnav.experiments import learning, trials
from antnav.robot import rulebase
from antnav.robot.brain import Brain
from antnav.robot.rulebase import RuleBase
from antnav.swarm import Swarm

ROOT = Path(__file__).resolve().parents[1]
PROFILE = load_profile("default")


def _constant_rule_base(turn_bits: list[int], speed_bits: list[int]) -> RuleBase:
    """Every rule the same: whatever it sees, it turns and changes speed alike."""
    p = PROFILE.brain.population
    return RuleBase(0, 0, np.zeros((p, 6), np.int16), np.zeros((p, 8), np.int16),
                    np.tile(np.array(turn_bits, np.int8), (p, 1)),
                    np.tile(np.array(speed_bits, np.int8), (p, 1)))


STRAIGHT_ON = [0, 0, 0, 0, 0, 0, 0, 0, 0]  # 0 degrees
SPEED_UP = [1, 1, 1, 1, 1]


def test_the_trials_are_the_issues_eight_bearings_three_distances_a_wall_and_a_corridor():
    assert trials.trial_counts() == {"open": 24, "wall": 9, "corridor": 5}
    open_trials = [t for t in trials.TRIALS if t.situation == "open"]
    offsets = {(round(math.hypot(t.tx - t.x, t.ty - t.y)),
                round(math.degrees(math.atan2(t.ty - t.y, t.tx - t.x))) % 360)
               for t in open_trials}
    assert offsets == {(d, b) for d in (150, 300, 450) for b in range(0, 360, 45)}
    for t in trials.TRIALS:  # the target is out of reach at the start
        assert math.hypot(t.tx - t.x, t.ty - t.y) > PROFILE.world.capture_radius


def test_a_robot_that_only_drives_straight_captures_what_lies_dead_ahead():
    """Open: the three targets at bearing 0; wall: none (the wall is on the line, at every
    shift); corridor: only the trial that enters straight (the others meet a wall and stay
    there). It speeds up from 2 by 0.5 a tick to at most 4, and the first target is caught
    when the centre comes within the capture radius (50) of it, 100 d.u. on."""
    scores, seeker = learning.score([_constant_rule_base(STRAIGHT_ON, SPEED_UP)],
                                    PROFILE.world, PROFILE.brain)
    straight = scores[0]
    assert straight.captures == {"open": 3, "wall": 0, "corridor": 1}
    ticks, _ = trials.run(learning.controllers([_constant_rule_base(STRAIGHT_ON, SPEED_UP)],
                                               PROFILE.brain, BodyInfo()), PROFILE.world)
    first = [i for i, t in enumerate(trials.TRIALS) if t.situation == "open"][0]
    travelled = np.cumsum(np.minimum(4.0, 2.0 + 0.5 * np.arange(1, 40)))
    assert ticks[0, first] == int(np.argmax(travelled > 150 - 50)) + 1
    # Every wall trial ends against a wall (the obstacle, or the room's for the headings
    # that miss it), with one contact: a blocked robot stays where it is.
    assert straight.collisions["wall"] == 9
    assert seeker.captures["open"] == 24  # nothing in the way: the light leads it there
    assert seeker.captures["wall"] < 9  # no obstacle avoidance: behind the wall it sticks


def test_random_rule_bases_are_the_rules_each_robot_started_from():
    bases = learning.random_bases([0, 3], 7, PROFILE.brain, PROFILE.world)
    for base in bases:
        brain = Brain(base.robot, 7, PROFILE.brain, BodyInfo.from_wire(PROFILE.body.announce()))
        assert (brain.rules.ro == base.ro).all() and (brain.rules.ra == base.ra).all()
        assert (brain.rules.rd == base.rd).all() and (brain.rules.rv == base.rv).all()


@pytest.fixture(scope="module")
def short_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("learning") / "run"
    p = PROFILE
    swarm = Swarm("fig6b", 2, 3, False, p, ticks=800)
    swarm.run()
    swarm.write(out, render=False)
    return out


def test_a_run_keeps_every_robots_rules_at_each_quarter_and_at_its_end(short_run):
    assert rulebase.snapshot_ticks(800) == [200, 400, 600, 800]
    bases = rulebase.load_run(short_run)
    assert [(b.tick, b.robot) for b in bases] == [(t, r) for t in (200, 400, 600, 800)
                                                  for r in (0, 1)]
    # The last snapshot is the brains' rules at the end of the run.
    p = PROFILE
    again = Swarm("fig6b", 2, 3, False, p, ticks=800)
    again.run()
    for base in bases[-2:]:
        rules = again.brains[base.robot].rules
        assert (rules.ro == base.ro).all() and (rules.rd == base.rd).all()


def test_the_command_reports_per_robot_and_ends_with_the_totals(short_run):
    done = subprocess.run([sys.executable, "-m", "antnav.experiments", "learning",
                           str(short_run)], capture_output=True, text=True, cwd=ROOT,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    doc = json.loads((short_run / learning.LEARNING_FILE).read_text())
    final = doc["final"]
    assert lines[-1] == (f"learnt {final['learnt']} captures, random {final['random']}, "
                         f"ratio {learning.ratio(final['learnt'], final['random']):.2f}")
    assert sum(line.startswith("  robot ") for line in lines) == 2
    assert sorted(doc["learnt"]) == ["200", "400", "600", "800"]
    assert (short_run / "learning.png").is_file()


def test_a_folder_without_kept_rules_is_one_error_line(tmp_path):
    (tmp_path / "summary.json").write_text(json.dumps({"scenario": "fig6b", "seed": 1}))
    done = subprocess.run([sys.executable, "-m", "antnav.experiments", "learning",
                           str(tmp_path)], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1].startswith("error: ")
    assert "kept no rule bases" in done.stderr


def test_the_baseline_cache_gives_the_same_test(short_run, tmp_path):
    """calibrate keeps the random rule bases' and the seeker's scores, which do not depend
    on how a run learnt; a test that reads them is the test that computes them."""
    plain = learning.examine_run(short_run, final_only=True).to_dict()
    cache = tmp_path / "cache"
    first = learning.examine_run(short_run, final_only=True, cache=cache).to_dict()
    assert len(list(cache.glob("baseline-*.json"))) == 1
    again = learning.examine_run(short_run, final_only=True, cache=cache).to_dict()
    assert plain == first == again


@pytest.mark.parametrize("profile", ["default", "literal"])  # literal: the light capture
def test_stopping_at_a_repeated_state_gives_what_running_every_tick_gives(profile):
    # Random rule bases get stuck against walls, turning through the same headings: the
    # shortcut must count the same captures, capture ticks and collisions as the full loop.
    p = load_profile(profile)
    body = BodyInfo.from_wire(p.world.body.announce())
    bases = learning.random_bases(range(3), 7, p.brain, p.world)
    frozen = learning.controllers(bases, p.brain, body)
    fast = trials.run(frozen, p.world, skip_cycles=True)
    full = trials.run(frozen, p.world, skip_cycles=False)
    assert np.array_equal(fast[0], full[0]) and np.array_equal(fast[1], full[1])
    assert (full[0] < 0).any() and full[1].sum() > 0  # uncaptured trials and collisions
