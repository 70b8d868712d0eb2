"""The learner against a control: the random-rewriting brains, the controls command's
figures and the declared rule that ranks a stage's candidates, and Holm's correction."""

import json

import numpy as np
import pytest

from antnav import Swarm
from antnav.base.settings.brain_config import BodyInfo, BrainConfig
from antnav.experiments import controls
from antnav.experiments.stats import holm
from antnav.robot import evolution
from antnav.robot.brain import learning_mode
from antnav.robot.rules import RulePopulation


def test_learning_modes_are_named_and_a_wrong_one_is_refused():
    assert learning_mode(True) == "learn" and learning_mode(np.bool_(False)) == "frozen"
    assert learning_mode("random-slots") == "random-slots"
    with pytest.raises(ValueError, match="learning must be True, False or one of"):
        Swarm("fig6b", learning="randomly")
    with pytest.raises(TypeError, match="learning must be"):
        Swarm("fig6b", learning=1)


def _population(seed: int = 3) -> RulePopulation:
    return RulePopulation(BrainConfig(), BodyInfo(), np.random.default_rng(seed))


@pytest.mark.parametrize("replacement", ["least_similar", "parents", "worst"])
def test_random_rewriting_takes_the_learners_slots_with_random_content(replacement):
    config = BrainConfig()
    eo, ea = np.full(config.ro_genes, 100.0), np.full(config.ra_genes, 50.0)
    learner, control = _population(), _population()
    error = evolution.capture_direction_error(learner.turn, 7.0)
    slots = evolution.evolve(learner, eo, ea, error, 11, np.random.default_rng(1),
                             replacement=replacement)
    rewritten = evolution.rewrite_randomly(control, eo, ea, error, 11, np.random.default_rng(1),
                                           replacement=replacement)
    # The same rules go ("parents" draws the learner's roulette first, with the same draws).
    assert sorted(slots.tolist()) == sorted(rewritten.tolist())
    before = _population()
    untouched = np.setdiff1d(np.arange(control.size), rewritten)
    assert np.array_equal(control.ro[untouched], before.ro[untouched])
    # The new content is not bred from the population: the offspring differ from it.
    assert not np.array_equal(control.ro[rewritten], learner.ro[slots])


def test_random_slots_rewrite_as_many_rules_drawn_anywhere():
    config = BrainConfig()
    pop, learner_pop = _population(), _population()
    eo, ea = np.zeros(config.ro_genes), np.zeros(config.ra_genes)
    chosen = evolution.rewrite_randomly(pop, eo, ea, np.zeros(pop.size), 12,
                                        np.random.default_rng(5), slots="random")
    learners = evolution.rewrite_randomly(learner_pop, eo, ea, np.zeros(pop.size), 12,
                                          np.random.default_rng(5))
    assert len(set(chosen.tolist())) == 12
    assert set(chosen.tolist()) != set(learners.tolist())  # not the least similar rules
    # The least similar twelve are a block at one end of the similarity order; random ones
    # spread over it.
    order = np.argsort(np.argsort(pop.similarity(eo, ea), kind="stable"), kind="stable")
    assert order[chosen].min() < pop.size - 12


def test_a_control_rewrites_at_each_of_its_events_and_the_summary_says_which():
    counts = {}
    for mode in ("learn", "random", "random-slots", "frozen"):
        swarm = Swarm("fig6b", seed=300, pheromone=False, ticks=1500, learning=mode)
        swarm.run()
        counts[mode] = swarm.summary().get("learning", "absent")
        brains = swarm.brains.values()
        evolutions = sum(b.stats.evolutions for b in brains)
        events = sum(b.stats.collisions + b.stats.captures + b.stats.monotony for b in brains)
        assert evolutions == (0 if mode == "frozen" else events), mode
        first = Swarm("fig6b", seed=300, pheromone=False, ticks=1, learning=mode)
        changed = [not np.array_equal(b.rules.ro, first.brains[r].rules.ro)
                   for r, b in swarm.brains.items()]
        assert any(changed) == (mode != "frozen"), mode  # a control really rewrites rules
    assert counts == {"learn": "absent", "random": "random", "random-slots": "random-slots",
                      "frozen": False}


def test_holm_keeps_the_smallest_ps_until_one_fails_its_share_of_alpha():
    # Five tests at 0.05: 0.001 <= 0.01, 0.011 <= 0.0125, then 0.02 > 0.0167 stops the rest.
    assert holm([0.02, 0.001, 0.5, 0.011, None]) == [False, True, False, True, False]
    # One of five at 0.031 is significant alone and not after the correction.
    assert holm([0.031, 0.2, 0.3, 0.4, 0.5]) == [False] * 5


def _run(folder, name, per_robot, events=()):
    run = folder / name
    run.mkdir(parents=True)
    (run / "summary.json").write_text(json.dumps({"per_robot": per_robot}))
    (run / "events.csv").write_text("tick,robot,event\n" +
                                    "".join(f"{t},0,{e}\n" for t, e in events))
    (run / "trails.csv").write_text("tick,robot,length\n")


def test_the_controls_figures_pair_robot_by_robot_and_count_quarters(tmp_path):
    learner, control = tmp_path / "l", tmp_path / "c"
    def rows(caps, cols):
        return [{"robot": r, "captures": a, "collisions": b, "mean_speed": 1.0}
                for r, (a, b) in enumerate(zip(caps, cols))]

    _run(learner, "off-seed360", rows([5, 6], [1, 2]),
         events=[(0, "capture"), (250, "capture"), (999, "capture"), (500, "collision")])
    _run(control, "off-seed360", rows([3, 1], [9, 9]))
    f = controls.table_figures(learner, control, ticks=1000)
    assert (f.captures, f.control_captures, f.collisions, f.control_collisions) == (11, 4, 3, 18)
    assert f.robots == 2 and f.collisions_per_robot_iteration == 3 / 2000
    assert controls.quarter_captures(learner, 1000) == [1.0, 1.0, 0.0, 1.0]


def test_the_declared_rule_ranks_eligible_first_then_cells_then_distance():
    def c(name, within, distance, eligible):
        return controls.Candidate(name, within, distance, eligible, {}, [], None)

    ranked = controls.rank([c("near-but-loses", 9, 0.1, False), c("b", 5, 0.3, True),
                            c("a", 5, 0.2, True), c("more-cells", 6, 0.5, True)])
    assert [x.name for x in ranked] == ["more-cells", "a", "b", "near-but-loses"]


def test_an_ablation_switches_one_part_of_the_mechanism_off_and_says_so():
    fields = {}
    for part in ("", "repulsive-deposits", "attractive-deposits", "cr"):
        swarm = Swarm("fig6b", seed=300, ticks=1500, ablate=part)
        swarm.run()
        field = swarm.field
        fields[part] = (int((field.repulsive > 0).sum()), int((field.attractive > 0).sum()))
        assert swarm.summary().get("ablate", "") == part
    assert min(fields[""]) > 0  # (repulsive cells, attractive cells)
    assert fields["repulsive-deposits"][0] == 0 < fields["repulsive-deposits"][1]
    assert fields["attractive-deposits"][1] == 0 < fields["attractive-deposits"][0]
    brain = Swarm("fig6b", seed=300, ticks=1, ablate="cr").brains[0]
    assert brain.concentration_factors("repulsive", 20) == (1.0, 1.0)
    assert brain.concentration_factors("attractive", 20) == (1.0, 3.0)
    # Without pheromone there is nothing to ablate: the run is the plain off run.
    off = Swarm("fig6b", seed=300, pheromone=False, ticks=10, ablate="cr")
    assert off.ablate == "" and "ablate" not in off.summary()
    with pytest.raises(ValueError, match="ablate must be one of"):
        Swarm("fig6b", ablate="deposits")


def test_a_resumed_sweep_never_takes_a_run_of_another_control_or_ablation(tmp_path):
    from antnav.experiments.runner import simulated
    from antnav.experiments.sweep import plan_sweep

    plain = plan_sweep(["table4"], seeds=[300], arms=("on",), scale=0.002, out=tmp_path)[0]
    plain.out.mkdir(parents=True)
    swarm = Swarm("fig6b", 3, 300, True, ticks=plain.ticks)
    swarm.run()
    swarm.write(plain.out, render=False)
    assert simulated(plain)
    for other in (dict(control="random"), dict(ablate="cr")):
        spec = plan_sweep(["table4"], seeds=[300], arms=("on",), scale=0.002, out=tmp_path,
                          **other)[0]
        assert spec.out == plain.out and not simulated(spec), other
    # The off arm of an ablation is the whole mechanism's off run.
    off = plan_sweep(["table4"], seeds=[300], arms=("off",), scale=0.002, out=tmp_path,
                     ablate="cr")[0]
    assert off.ablate == ""
