"""Results that cannot drift silently: for every built-in profile in fig4, fig6a and fig6b, a
short in-process run's summary, events, trails, series, final field and rule bases hash to a
recorded fingerprint. A change that alters any result, however slightly, fails here and must
say so and record the new figure (``python tests/test_fingerprints.py`` prints them all).

The distributed run gives the same results as the in-process one (tests/test_swarm.py), so
these hold for it too."""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

import antnav
from antnav.robot import rulebase
from antnav.world import results

PROFILES = ("default", "second-search", "legacy", "literal", "pheromone")
SCENARIOS = ("fig4", "fig6a", "fig6b")
# Long enough for every event kind to happen in every arena (captures, collisions, monotony,
# trails, every generation), short enough for the twelve runs to take seconds.
TICKS, ROBOTS, SEED, EVERY = 400, 3, 300, 50

# Recorded with `python tests/test_fingerprints.py`; the same before the package's layout
# changed (one import name per module) as after it.
RECORDED = {
    # `default` since the speed-and-arena stage turned the speed evaluations off; its values
    # before are `second-search`'s (the same values hash, 520e4339c848d661; the summary
    # records the profile's name, so the fingerprint moved with it).
    ('default', 'fig4'): '9a1430a0e014417d',
    ('default', 'fig6a'): 'a37040f51db39414',
    ('default', 'fig6b'): '106baf1c7d7cc856',
    ('second-search', 'fig4'): 'e1ed238fe08d3a2e',
    ('second-search', 'fig6a'): '62cdba0560e70418',
    ('second-search', 'fig6b'): '5f7de058df52a226',
    ('legacy', 'fig4'): '0c607cb13bf31183',
    ('legacy', 'fig6a'): '3c5db9fb6fe41f03',
    ('legacy', 'fig6b'): 'c72b2d252f29aae6',
    ('literal', 'fig4'): '89ac782151241350',
    ('literal', 'fig6a'): 'a844dc87a0406aff',
    ('literal', 'fig6b'): 'f97bde9116de5d3a',
    ('pheromone', 'fig4'): '5025b26275a0591b',
    ('pheromone', 'fig6a'): '59808f342cdcd8d9',
    ('pheromone', 'fig6b'): '5d1fbe4ca3d70117',
}


def fingerprint(out: Path) -> str:
    """One hash over everything a run leaves that a seed fixes."""
    digest = hashlib.sha256()
    summary = json.loads((out / "summary.json").read_text())
    digest.update(json.dumps(results.comparable(summary), sort_keys=True).encode())
    for name in ("events.csv", "trails.csv", results.SERIES_FILE, results.FIELD_FILE):
        digest.update(name.encode())
        digest.update((out / name).read_bytes())
    for base in rulebase.load(out / rulebase.RULES_FILE):
        digest.update(f"{base.robot}@{base.tick}".encode())
        for part in ("ro", "ra", "rd", "rv"):
            digest.update(np.ascontiguousarray(getattr(base, part)).tobytes())
    return digest.hexdigest()[:16]


def run_fingerprint(profile: str, scenario: str, folder: Path) -> str:
    out = folder / f"{profile}-{scenario}"
    antnav.run(scenario=scenario, robots=ROBOTS, ticks=TICKS, seed=SEED, profile=profile,
               every=EVERY, out=out, progress=False)
    return fingerprint(out)


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("profile", PROFILES)
def test_a_seed_gives_the_recorded_results(profile, scenario, tmp_path):
    assert run_fingerprint(profile, scenario, tmp_path) == RECORDED[profile, scenario]


if __name__ == "__main__":  # print the figures to record
    import tempfile

    with tempfile.TemporaryDirectory() as scratch:
        for p in PROFILES:
            for s in SCENARIOS:
                print(f"    ({p!r}, {s!r}): {run_fingerprint(p, s, Path(scratch))!r},",
                      flush=True)
    sys.exit(0)
