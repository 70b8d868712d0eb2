"""Seeds 100-299 are kept for independent checks: one parser (antnav.base.values) refuses
them for every entry point, in one line naming the parameter as its caller spells it, and
ANTNAV_ALLOW_RESERVED_SEEDS=1 lets the check itself run them."""

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import antnav
from antnav.base import values
from antnav.experiments.sweep import plan_sweep

ROOT = Path(__file__).resolve().parents[1]
ALLOW = "ANTNAV_ALLOW_RESERVED_SEEDS"
WHY = ("seeds 100-299 are kept for independent checks (new experiments take seeds from 300 "
       "up; the check itself runs them with ANTNAV_ALLOW_RESERVED_SEEDS=1)")


@pytest.fixture(autouse=True)
def _no_check(monkeypatch):
    monkeypatch.delenv(ALLOW, raising=False)  # whatever the shell running the tests says


def _refusal(argv: list[str], **env: str) -> str:
    """The one line a command refuses with (exit 2)."""
    done = subprocess.run([sys.executable, *argv], cwd=ROOT, capture_output=True, text=True,
                          timeout=120, env=_env(**env))
    assert done.returncode == 2, (done.returncode, done.stderr)
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    return lines[0]


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != ALLOW}
    return {**env, **extra}


def test_a_seed_is_refused_from_100_to_299_naming_it_and_why():
    assert [values.seed(s) for s in (0, 99, 300, np.int64(301))] == [0, 99, 300, 301]
    for reserved in (100, 150, 299, np.int32(200)):
        with pytest.raises(ValueError) as refused:
            values.seed(reserved, "--seed")
        assert str(refused.value) == f"--seed {int(reserved)} is reserved: {WHY}"


def test_a_range_of_seeds_is_refused_when_it_reaches_into_the_reserved_ones():
    assert values.seed_range(90, 10) == range(90, 100)
    assert values.seed_range(300, 20, values.FLAG) == range(300, 320)
    with pytest.raises(ValueError) as refused:
        values.seed_range(90, 20, values.FLAG)
    assert str(refused.value) == ("--first-seed 90 --seeds 20 runs seeds 90-109, of which "
                                  f"seeds 100-109 are reserved: {WHY}")
    with pytest.raises(ValueError, match=r"^first_seed=299, seeds=1: seed 299 is reserved"):
        values.seed_range(299, 1)
    with pytest.raises(ValueError, match="first_seed=50, seeds=300 runs seeds 50-349, of "
                                         "which seeds 100-299 are reserved"):
        values.seed_range(50, 300)


def test_a_list_of_seeds_reads_ranges_and_commas_and_refuses_reserved_ones():
    assert values.seed_list("310-313") == [310, 311, 312, 313]
    assert values.seed_list("302, 300,300-301") == [300, 301, 302]
    assert values.seed_list("5") == [5]
    for bad, why in (("299-300", "seed 299 is reserved"), ("90-110", "seeds 100-110 are"),
                     ("150", "seed 150 is"), ("5-3", "5-3 is not a range"),
                     ("x", "expected seeds like"), ("", "expected seeds like"),
                     ("-3", "expected seeds like"), ("300,", "expected seeds like")):
        with pytest.raises(ValueError, match=why) as refused:
            values.seed_list(bad, "--seeds")
        assert str(refused.value).startswith(f"--seeds {bad!r}: ")


def test_the_variable_lets_the_check_through_read_at_each_call(monkeypatch):
    monkeypatch.setenv(ALLOW, "1")
    assert values.seed(150) == 150
    assert values.seed_range(90, 20) == range(90, 110)
    assert values.seed_list("199-201") == [199, 200, 201]
    monkeypatch.setenv(ALLOW, "yes")  # only 1 says it
    with pytest.raises(ValueError):
        values.seed(150)
    monkeypatch.delenv(ALLOW)
    with pytest.raises(ValueError):
        values.seed_list("150")


def test_python_refuses_a_reserved_seed_before_running(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="^" + re.escape(f"seed 150 is reserved: {WHY}") + "$"):
        antnav.Swarm("fig6b", robots=2, seed=150, ticks=10)
    with pytest.raises(ValueError, match="^seed 299 is reserved"):
        antnav.run(scenario="fig6b", robots=2, ticks=10, seed=299, progress=False)
    with pytest.raises(ValueError, match=r"^seeds=\[300, 150\]: seed 150 is reserved"):
        antnav.sweep(scenarios=["fig6b"], seeds=[300, 150], out=tmp_path / "a", progress=None)
    with pytest.raises(ValueError, match="^first_seed=90, seeds=20 runs seeds 90-109, of which "
                                         "seeds 100-109 are reserved"):
        antnav.sweep(["table4"], seeds=20, first_seed=90, out=tmp_path / "b", progress=None)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
    monkeypatch.setenv(ALLOW, "1")
    assert antnav.Swarm("fig6b", robots=2, seed=150, ticks=10).run().summary["seed"] == 150
    assert [s.seed for s in plan_sweep(["table4"], seeds=2, first_seed=199, arms="off",
                                      out=tmp_path / "c")] == [199, 200]


def test_launch_refuses_a_reserved_seed_in_one_line_and_runs_it_for_the_check(tmp_path):
    line = _refusal(["launch.py", "--seed", "150", "--robots", "1", "--ticks", "5"])
    assert line == f"error: --seed 150 is reserved: {WHY}"
    done = subprocess.run([sys.executable, "launch.py", "--seed", "150", "--robots", "1",
                           "--ticks", "5", "--inprocess", "--out", str(tmp_path / "run")],
                          cwd=ROOT, capture_output=True, text=True, timeout=120,
                          env=_env(**{ALLOW: "1"}))
    assert done.returncode == 0, done.stderr
    assert '"seed": 150' in (tmp_path / "run" / "summary.json").read_text()


def test_reproduce_refuses_a_range_that_overlaps_the_reserved_seeds(tmp_path):
    for command in (["reproduce", "all"], ["calibrate"]):
        out = tmp_path / command[0]
        line = _refusal(["-m", "antnav.experiments", *command, "--first-seed", "90", "--seeds",
                         "20", "--out", str(out)])
        assert line.startswith("error: --first-seed 90 --seeds 20 runs seeds 90-109, of which "
                               f"seeds 100-109 are reserved: {WHY}")
        assert not out.exists()


def test_a_tool_refuses_reserved_seeds_in_one_line():
    line = _refusal(["tools/frozen_control.py", "--ticks", "10", "--seeds", "298-301"])
    assert line == ("error: --seeds '298-301': seeds 298-299 are reserved: "
                    f"{WHY} (python tools/frozen_control.py --help lists the options)")
    line = _refusal(["-m", "antnav.experiments.probes.learnable", "probe", "--seeds", "150",
                     "--out", "unused"])
    assert line.startswith("error: --seeds '150': seed 150 is reserved")
