"""antnav.sweep from a plain script and its local pool: the script runs once (its workers
never import it), the workers are as many as ``jobs`` and end with the sweep, the result is
one table whose runs open as antnav.Run, and what a caller types is checked."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import antnav
from antnav import load_profile
from antnav.experiments.pool import WORKER_MODULE
from antnav.experiments.runner import RunSpec, run_one
from antnav.experiments.sweep import plan_sweep
from antnav.launcher.processes import children_of, cmdline
from antnav.world import results

SMALL = {"scenarios": ["fig6b"], "robots": 2, "ticks": 40, "progress": None}


def _workers() -> list[int]:
    return [p for p in children_of(os.getpid()) if WORKER_MODULE in cmdline(p)]


class Watch:
    """A progress stream that notes, at each line, the pool's workers alive."""

    def __init__(self, on_line=None) -> None:
        self.seen: list[list[int]] = []
        self.on_line = on_line

    def write(self, text: str) -> None:
        if text.startswith("["):
            self.seen.append(_workers())
            if self.on_line is not None:
                self.on_line(self)

    def flush(self) -> None:
        pass


def test_a_script_without_a_main_guard_sweeps_and_runs_once(tmp_path):
    """The docs' sweep pasted into a .py file: multiprocessing's spawn ran the whole script
    again in every worker (as __mp_main__) and broke the pool."""
    marks = tmp_path / "marks.txt"
    script = tmp_path / "my_sweep.py"
    script.write_text(textwrap.dedent(f"""\
        import antnav

        with open({str(marks)!r}, "a") as f:
            f.write("the script's top level ran\\n")
        result = antnav.sweep(scenarios=["fig6b"], seeds=[300, 301], arms=("off", "on"),
                              robots=2, ticks=40, jobs=2, out={str(tmp_path / "out")!r},
                              progress=None)
        print(len(result), result.timing["ran"], sorted(set(result["status"].tolist())))
        """))
    # A robot.py beside the script, as a robotics user would have: the workers never see it.
    (tmp_path / "robot.py").write_text("raise SystemExit('a user module was imported')\n")
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split("\n")[0] == "4 4 ['ran']"
    assert marks.read_text().splitlines() == ["the script's top level ran"]
    assert "Traceback" not in done.stderr


def test_the_pool_computes_what_the_run_function_computes_here(tmp_path):
    profile = load_profile("default")
    specs = plan_sweep(seeds=[300, 301], arms=("on", "off"), out=tmp_path / "pool",
                       profile=profile, **{k: v for k, v in SMALL.items() if k != "progress"})
    result = antnav.sweep(seeds=[300, 301], arms=("on", "off"), out=tmp_path / "pool", jobs=2,
                          **SMALL)
    assert result.specs == specs
    for spec in specs:
        here = dataclasses.replace(spec, out=tmp_path / "here" / spec.out.name)
        run_one(here)
        for name in ("events.csv", "trails.csv", "pheromone_field.json"):
            assert (here.out / name).read_bytes() == (spec.out / name).read_bytes(), name
        pool, mine = (json.loads((p / "summary.json").read_text())
                      for p in (spec.out, here.out))
        assert results.comparable(pool) == results.comparable(mine)


@pytest.mark.parametrize("jobs", [1, 2])
def test_the_pool_has_as_many_workers_as_jobs_and_none_after(jobs, tmp_path):
    watch = Watch()
    result = antnav.sweep(seeds=[300, 301, 302], arms=("on", "off"), out=tmp_path, jobs=jobs,
                          **{**SMALL, "progress": watch})
    assert len(result) == 6 and result.timing["jobs"] == jobs
    assert len(watch.seen) == 6
    # Until the last runs are handed out every worker is busy: jobs of them, never more.
    assert max(len(w) for w in watch.seen) == jobs == len(watch.seen[0])
    assert _workers() == []


def test_a_worker_that_dies_fails_its_run_and_the_others_go_on(tmp_path):
    from antnav.experiments.sweep import run_sweep

    # The long run goes first (largest first) to the first worker started; the short ones
    # pass through the second, so at the first line the first is inside the long run.
    long = plan_sweep(scenarios=["fig6b"], seeds=[300], arms="off", robots=2, ticks=100_000,
                      out=tmp_path / "long")
    short = plan_sweep(scenarios=["fig6b"], seeds=[301, 302, 303], arms="off", robots=2,
                       ticks=40, out=tmp_path / "short")

    def kill_the_first_worker(watch: Watch) -> None:
        if len(watch.seen) == 1:
            os.kill(min(watch.seen[0]), signal.SIGKILL)  # pids grow: the first started

    result = run_sweep([*long, *short], jobs=2, keep_going=True,
                       progress=Watch(kill_the_first_worker))
    assert list(result["status"]) == ["failed", "ran", "ran", "ran"]
    assert result.failed == {long[0].label: "WorkerError: the worker computing fig6b off seed "
                                            "300 was killed by signal 9"}
    assert result.timing["ran"] == 4 and _workers() == []
    assert all((s.out / "summary.json").exists() for s in short)


def test_the_first_failure_stops_the_other_workers_at_once(tmp_path):
    bad = RunSpec("t", "no-such-arena", 1, 5, 1, False, tmp_path / "bad", load_profile("default"))
    long = plan_sweep(scenarios=["fig6b"], seeds=[300], arms="off", robots=3, ticks=200_000,
                      out=tmp_path)
    from antnav.experiments.sweep import run_sweep

    watch = Watch()
    with pytest.raises(Exception, match="no-such-arena") as raised:
        run_sweep([*long, bad], jobs=2, progress=watch)
    assert any("raised in a sweep worker" in note for note in raised.value.__notes__)
    assert _workers() == []  # the long run's worker did not finish it first
    assert not (long[0].out / "summary.json").exists()


def test_the_result_is_one_table_with_a_short_repr_whose_runs_open_as_runs(tmp_path):
    result = antnav.sweep(seeds=np.arange(300, 303), arms=("off", "on"), out=tmp_path, jobs=2,
                          **SMALL)
    assert isinstance(result, antnav.SweepResult) and isinstance(result, antnav.Table)
    assert len(result) == 6
    assert result.columns[:9] == ("label", "table", "scenario", "seed", "arm", "profile",
                                  "variant", "robots", "ticks")
    assert {"collisions", "captures", "monotony", "intact_trails", "status", "out"} \
        <= set(result.columns)
    assert list(result["seed"]) == [300, 300, 301, 301, 302, 302]
    assert list(result["arm"]) == ["off", "on"] * 3
    assert set(result["profile"]) == {"default"} and result["captures"].dtype.kind == "i"
    text = repr(result)
    assert len(text.splitlines()) <= 8 and len(text) < 1000
    assert text.startswith("SweepResult: 6 runs of fig6b, 3 seeds, 6 ran, 0 resumed, 0 failed")
    assert "<table>" in result._repr_html_() and "fig6b off seed 300" in result._repr_html_()
    for i, row in enumerate(result):
        run = result.load(i)
        assert isinstance(run, antnav.Run) and run.out == Path(row.out)
        assert run.totals["captures"] == row.captures and run.summary["seed"] == row.seed
        assert run.summary["pheromone"] == (row.arm == "on")
    assert result.load("fig6b on  seed 301").summary["seed"] == 301
    with pytest.raises(KeyError, match="no run labelled"):
        result.load("nothing")
    pandas = pytest.importorskip("pandas")
    frame = result.to_pandas()
    assert isinstance(frame, pandas.DataFrame) and frame.shape == (6, len(result.columns))


def test_the_learning_test_s_figures_are_columns(tmp_path):
    result = antnav.sweep(["table4"], seeds=[300], arms="off", scale=0.002, learning="final",
                          out=tmp_path, jobs=1, progress=None)
    learning = json.loads((result.runs[0].out / "learning.json").read_text())["final"]
    row = result[0]
    assert (row.learning_tick, row.learning_learnt, row.learning_random,
            row.learning_seeker_per_robot) == (learning["tick"], learning["learnt"],
                                               learning["random"],
                                               learning["seeker_per_robot"])


@pytest.mark.parametrize("kwargs, error, message", [
    ({"ticks": "5"}, TypeError, "ticks must be an integer, got '5'"),
    ({"ticks": 0}, ValueError, "ticks must be at least 1, got 0"),
    ({"robots": -1}, ValueError, "robots must be at least 1, got -1"),
    ({"robots": 2.0}, TypeError, "robots must be an integer"),
    ({"seeds": "3"}, TypeError, "seeds must be a count or the seeds themselves"),
    ({"seeds": [-5]}, ValueError, "seeds must be at least 0, got -5"),
    ({"seeds": 0}, ValueError, "seeds must be at least 1, got 0"),
    ({"first_seed": -1}, ValueError, "first_seed must be at least 0, got -1"),
    ({"arms": "maybe"}, ValueError, "arms must be True, False, 'on' or 'off', got 'maybe'"),
    ({"arms": [1]}, TypeError, "arms must be True, False, 'on' or 'off', got 1"),
    ({"arms": []}, ValueError, "arms must hold 'on' and/or 'off'"),
    ({"scale": "1"}, TypeError, "scale must be a number"),
    ({"jobs": 0}, ValueError, "jobs must be at least 1, got 0"),
    ({"jobs": "2"}, TypeError, "jobs must be an integer"),
    ({"out": 5}, TypeError, "out must be a folder"),
    ({"progress": "yes"}, TypeError, "progress must be a stream"),
    ({"learning": "some"}, ValueError, "learning must be '', 'final' or 'all'"),
])
def test_bad_inputs_name_the_python_parameter(kwargs, error, message, tmp_path):
    args = {**SMALL, "seeds": 1, "out": tmp_path, **kwargs}
    with pytest.raises(error) as raised:
        antnav.sweep(**args)
    text = str(raised.value)
    assert text.startswith(message) and "--" not in text and "\n" not in text
    assert not list(tmp_path.iterdir())  # refused before any run


@pytest.mark.parametrize("arms, flags", [
    (True, [True]), (False, [False]), ("on", [True]), ("OFF", [False]),
    ([False, "on"], [False, True]), ((np.bool_(True),), [True]), (("on", True), [True]),
])
def test_arms_take_booleans_or_on_and_off(arms, flags, tmp_path):
    specs = plan_sweep(scenarios=["fig6b"], seeds=[300], arms=arms, out=tmp_path)
    assert [s.pheromone for s in specs] == flags


def test_numpy_integers_are_integers(tmp_path):
    specs = plan_sweep(scenarios=["fig6b"], seeds=np.int64(2), first_seed=np.int32(300),
                       robots=np.int64(2), ticks=np.int16(40), arms="off", out=tmp_path)
    assert [(s.seed, s.robots, s.ticks) for s in specs] == [(300, 2, 40), (301, 2, 40)]
    assert all(type(v) is int for s in specs for v in (s.seed, s.robots, s.ticks))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")
def test_ctrl_c_stops_a_script_s_sweep_and_its_workers_at_once(tmp_path):
    """Ctrl-C reaches the terminal's whole process group: the sweep stops its workers, which
    print nothing of their own."""
    script = tmp_path / "long.py"
    script.write_text("import antnav\n"
                      "antnav.sweep(scenarios=['fig6b'], seeds=[300, 301], arms='off', "
                      f"robots=3, ticks=500_000, jobs=2, out={str(tmp_path / 'out')!r})\n")
    sweep = subprocess.Popen([sys.executable, str(script)], cwd=tmp_path, text=True,
                             stderr=subprocess.PIPE, start_new_session=True)
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 60
        while len(workers) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)
            workers = [p for p in children_of(sweep.pid) if WORKER_MODULE in cmdline(p)]
        assert len(workers) == 2, "the pool never started"
        time.sleep(2.0)  # inside their runs
        os.killpg(sweep.pid, signal.SIGINT)
        _, stderr = sweep.communicate(timeout=30)
    finally:
        if sweep.poll() is None:
            os.killpg(sweep.pid, signal.SIGKILL)
            sweep.wait()
        for w in workers:
            with contextlib.suppress(ProcessLookupError):
                os.kill(w, signal.SIGKILL)
    assert sweep.returncode != 0
    assert stderr.count("KeyboardInterrupt") == 1 and stderr.count("Traceback") == 1, stderr
    assert not [w for w in workers if Path(f"/proc/{w}").exists()
                and WORKER_MODULE in cmdline(w)]
    assert not list((tmp_path / "out").glob("runs/*/*/summary.json"))
