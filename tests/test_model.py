"""antnav.Swarm, the model every in-process entry point steps: stepping in parts is the
whole run, its state can be read between ticks, the series adds up to the totals in both
modes, and what a Python caller types is checked."""

from __future__ import annotations

import json
import os
import warnings

import numpy as np
import pytest
from swarm_helpers import children_of

import antnav
from antnav.runs import PartialRunWarning, RunFolderError


def _swarm(**kw):
    return antnav.Swarm(**{"scenario": "fig6b", "robots": 3, "seed": 4, "ticks": 600, **kw})


def test_stepping_in_parts_gives_the_whole_run():
    one = _swarm()
    whole = one.run()
    parts = _swarm()
    parts.step(250)
    assert parts.tick == 250 and not parts.result().summary["complete"]
    parts.step(1).step(49)
    assert parts.tick == 300
    run = parts.run()  # on to the run's length
    assert parts.tick == 600 and run.summary["complete"]
    assert run.same_results(whole)
    assert [(b.robot, b.tick) for b in parts.rule_bases] == \
        [(b.robot, b.tick) for b in one.rule_bases] and len(one.rule_bases) == 3 * 4
    assert all(np.array_equal(a.ro, b.ro) and np.array_equal(a.rd, b.rd)
               for a, b in zip(parts.rule_bases, one.rule_bases))


def test_the_in_memory_run_is_what_its_folder_loads_back(tmp_path):
    swarm = _swarm(every=50)
    run = swarm.run()
    swarm.write(tmp_path / "r", render=False)
    loaded = antnav.Run.load(tmp_path / "r")
    assert loaded.same_results(run) and loaded.series == run.series
    assert antnav.run(scenario="fig6b", robots=3, seed=4, ticks=600, every=50,
                      progress=False).same_results(run)


def test_the_state_between_ticks():
    swarm = _swarm(every=100)
    swarm.step(120)
    now = swarm.robots
    assert now.columns == ("robot", "x", "y", "heading", "speed", "target", "collisions",
                           "captures", "monotony", "intact_trails")
    assert list(now["robot"]) == [0, 1, 2]
    assert int(now["collisions"].sum()) == swarm.totals["collisions"]
    body = swarm.profile.body
    assert all(body.min_speed <= v <= body.max_speed for v in now["speed"])
    assert all(0 <= x <= swarm.scenario.width for x in now["x"])
    # A look at the field changes nothing: the run goes on as if unseen.
    looked = swarm.field
    assert looked.kinds.shape == (60, 60)
    swarm.run()
    assert swarm.result().same_results(_swarm(every=100).run())


def test_observers_are_called_on_their_ticks():
    seen = []
    swarm = _swarm().observe(lambda s: seen.append(s.tick), every=150)
    swarm.run()
    assert seen == [150, 300, 450, 600]


def test_the_series_adds_up_to_the_totals():
    run = _swarm(every=70).run()  # 600 is no multiple of 70: the last tick is kept too
    series = run.series
    ticks = sorted(set(series["tick"]))
    assert ticks == [70, 140, 210, 280, 350, 420, 490, 560, 600]
    assert len(series) == 3 * len(ticks)
    last = series[series["tick"] == 600]
    for column, total in (("collisions", "collisions"), ("captures", "captures"),
                          ("monotony", "monotony"), ("intact_trails", "intact_trails")):
        assert int(last[column].sum()) == run.totals[total], column
    # cumulative counters never fall
    for rid in range(3):
        mine = series[series["robot"] == rid]
        assert np.all(np.diff(mine["collisions"]) >= 0)
    assert run.summary["series_every"] == 70
    assert _swarm().run().series is None


def test_a_distributed_run_gives_the_same_series(tmp_path):
    args = dict(scenario="fig6b", robots=2, ticks=300, seed=2, every=40, progress=False)
    here = antnav.run(**args)
    there = antnav.run(**args, distributed=True, out=tmp_path / "d")
    assert not children_of(os.getpid())
    assert there.series == here.series and there.same_results(here)
    assert (tmp_path / "d" / "series.csv").is_file()


def test_pheromone_off_as_a_string_means_off():
    off = antnav.run(scenario="fig6b", robots=2, ticks=50, pheromone="off", progress=False)
    assert off.summary["pheromone"] is False
    on = antnav.run(scenario="fig6b", robots=2, ticks=50, pheromone="on", progress=False)
    assert on.summary["pheromone"] is True


def test_numpy_integers_are_integers():
    run = antnav.run(scenario="fig6b", robots=np.int64(2), ticks=np.int32(30),
                     seed=np.arange(3)[2], every=np.int64(10), progress=False)
    assert (run.summary["robots"], run.summary["ticks"], run.summary["seed"]) == (2, 30, 2)
    assert type(run.summary["seed"]) is int


def test_a_progress_function_is_called_with_tick_and_total():
    calls = []
    antnav.run(scenario="fig6b", robots=2, ticks=300, progress=lambda t, n, tot:
               calls.append((t, n, tot["collisions"])))
    assert [c[:2] for c in calls] == [(100, 300), (200, 300), (300, 300)]


def test_an_existing_run_folder_is_refused_unless_overwritten(tmp_path):
    args = dict(scenario="fig6b", robots=2, ticks=30, progress=False, out=tmp_path / "r")
    first = antnav.run(**args)
    with pytest.raises(FileExistsError, match=r"holds a run already .*; give overwrite=True"):
        antnav.run(**{**args, "seed": 9})
    assert antnav.Run.load(tmp_path / "r").same_results(first)  # nothing lost
    again = antnav.run(**{**args, "seed": 9}, overwrite=True)
    assert antnav.Run.load(tmp_path / "r").same_results(again)


def _folder(tmp_path, name="r"):
    antnav.run(scenario="fig6b", robots=2, ticks=200, seed=3, progress=False,
               out=tmp_path / name, every=50)
    return tmp_path / name


def test_a_damaged_folder_is_one_error_naming_the_file(tmp_path):
    out = _folder(tmp_path)
    text = (out / "summary.json").read_text()
    (out / "summary.json").write_text(text[: len(text) // 2])
    with pytest.raises(RunFolderError, match=r"summary.json: not valid JSON .*truncated"):
        antnav.Run.load(out)
    (out / "summary.json").write_text(text)
    events = (out / "events.csv").read_text().splitlines()
    assert len(events) > 3
    (out / "events.csv").write_text("\n".join(events[:-2]) + "\n")
    with pytest.raises(RunFolderError, match=r"events.csv: .* events, but summary.json's totals"):
        antnav.Run.load(out)
    (out / "events.csv").unlink()
    with pytest.raises(RunFolderError, match=r"events.csv: missing"):
        antnav.Run.load(out)
    (out / "events.csv").write_text("\n".join(events) + "\n")
    (out / "series.csv").write_text("tick,robot\n1,2\n")
    with pytest.raises(RunFolderError, match=r"series.csv"):
        antnav.Run.load(out)
    with pytest.raises(FileNotFoundError, match="no such folder"):
        antnav.Run.load(tmp_path / "nothing")


def test_a_partial_run_says_so_when_loaded(tmp_path):
    out = _folder(tmp_path)
    summary = json.loads((out / "summary.json").read_text())
    summary["complete"] = False
    (out / "summary.json").write_text(json.dumps(summary))
    with pytest.warns(PartialRunWarning, match="a partial run: it stopped at tick 200"):
        antnav.Run.load(out)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        summary["complete"] = True
        (out / "summary.json").write_text(json.dumps(summary))
        antnav.Run.load(out)


def test_a_frozen_control_keeps_its_first_rules_and_says_so():
    frozen = antnav.Swarm("fig6b", seed=3, pheromone=False, ticks=600, learning=False)
    first = [b.rules.state() for b in frozen.brains.values()]
    frozen.run()
    assert frozen.totals["collisions"] + frozen.totals["captures"] > 0  # events happened
    assert [b.rules.state() for b in frozen.brains.values()] == first
    assert frozen.result().summary["learning"] is False
    learning = antnav.Swarm("fig6b", seed=3, pheromone=False, ticks=600).run()
    assert "learning" not in learning.summary  # a learning run's summary is as it always was
    with pytest.raises(ValueError, match="learning must be True, False or one of 'learn'"):
        antnav.Swarm("fig6b", learning="no")
    with pytest.raises(TypeError, match="learning must be True, False or one of"):
        antnav.Swarm("fig6b", learning=0)


@pytest.mark.parametrize("name, cut, needle", [
    ("events.csv", lambda t: t[:t.rindex(",") + 3], r"events.csv: line \d+ is cut short"),
    ("trails.csv", lambda t: t.rstrip("\n")[:-2], r"trails.csv: line \d+ is cut short"),
    ("series.csv", lambda t: t.rstrip("\n")[:-1], r"series.csv: line \d+ is cut short"),
    ("events.csv", lambda t: t + "7,0,co\n",
     r"events.csv: line \d+ \('7,0,co'\) is not a row of tick,robot,event: 'co' is not an "
     r"event"),
    ("trails.csv", lambda t: t + "7,0\n", r"trails.csv: line \d+ \('7,0'\) is not a row"),
])
def test_a_cut_or_garbled_line_is_one_error_naming_the_file_and_line(tmp_path, name, cut,
                                                                       needle):
    out = _folder(tmp_path)
    assert antnav.Run.load(out).trails.records.size > 0  # trails.csv has a line to cut
    path = out / name
    path.write_text(cut(path.read_text()))
    with pytest.raises(RunFolderError, match=needle):
        antnav.Run.load(out)


def test_a_series_without_its_last_tick_is_refused(tmp_path):
    out = _folder(tmp_path)
    lines = (out / "series.csv").read_text().splitlines(keepends=True)
    kept = [line for line in lines if not line.startswith("200,")]
    assert len(kept) == len(lines) - 2  # the two robots' rows of the last tick
    (out / "series.csv").write_text("".join(kept))
    with pytest.raises(RunFolderError, match=r"series.csv: its last tick is 150, the run's "
                                             r"200: truncated"):
        antnav.Run.load(out)
