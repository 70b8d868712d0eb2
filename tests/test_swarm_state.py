"""What antnav.Swarm holds between ticks, and what is made of it: a copy (copy.deepcopy,
pickle) goes on as the original, a run resumed after run(n) or result() is the straight run
(series too), and each robot's sense carries the pheromone under it, as in a distributed run.
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

import antnav

COPIES = {"deepcopy": copy.deepcopy, "pickle": lambda s: pickle.loads(pickle.dumps(s))}


def _same_run(a: antnav.Swarm, b: antnav.Swarm) -> None:
    """Two swarms at the same tick hold the same run: summary, tables, field, series and the
    rule bases at the quarters (a Run compares all but the last)."""
    ra, rb = a.result(), b.result()
    assert ra.comparable() == rb.comparable()
    assert ra.events == rb.events and ra.trails == rb.trails and ra.robots == rb.robots
    assert ra.field == rb.field
    assert ra.series == rb.series
    assert [(r.robot, r.tick) for r in a.rule_bases] == [(r.robot, r.tick) for r in b.rule_bases]
    for x, y in zip(a.rule_bases, b.rule_bases):
        for genes in ("ro", "ra", "rd", "rv"):
            assert np.array_equal(getattr(x, genes), getattr(y, genes)), (x.robot, x.tick)


# fig6b seed 300 is the reported case (learning rewrites rules from tick ~490 on).
CASES = {"fig6b-3": dict(scenario="fig6b", robots=3, seed=300, ticks=600, every=70)}


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("how", COPIES)
def test_a_copied_swarm_goes_on_as_the_original(how, case):
    args = CASES[case]
    straight = antnav.Swarm(**args)
    straight.run()
    original = antnav.Swarm(**args)
    original.step(300)
    twin = COPIES[how](original)
    assert twin.tick == 300 and twin.totals == original.totals
    twin.run()
    original.run()
    _same_run(twin, straight)
    _same_run(original, straight)
