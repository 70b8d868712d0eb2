"""The Python API (antnav.run, antnav.Run): the launcher's run in both modes, as tables."""

from __future__ import annotations

import math
import os
from dataclasses import replace

import numpy as np
import pytest
from swarm_helpers import children_of
from test_swarm import run_to_end, same_results

import antnav
from antnav.base.settings import apply_overrides, load_profile
from antnav.base.settings.brain_config import BrainConfig
from antnav.base.settings.checks import ProfileError
from antnav.base.settings.field_config import FieldConfig
from antnav.base.settings.world_config import WorldConfig
from antnav.swarm import Swarm
from antnav.tables import Table
from antnav.world.scenario import BUILTIN_SCENARIOS, ScenarioError, scenario_to_toml


def test_a_run_is_the_launchers_run_in_both_modes_and_loads_back(tmp_path):
    # A scenario of our own, given as an object: the distributed world reads it from a file
    # the API writes; launch.py gets the same scenario as a file.
    fig6b = BUILTIN_SCENARIOS["fig6b"]
    mine = replace(fig6b, name="three", targets=fig6b.targets[:3])
    (tmp_path / "three.toml").write_text(scenario_to_toml(mine))
    args = dict(scenario=mine, robots=3, ticks=300, seed=5, progress=False)
    inproc = antnav.run(**args, out=tmp_path / "inproc")
    dist = antnav.run(**args, distributed=True, out=tmp_path / "dist")
    assert not children_of(os.getpid()), "a process of the distributed run outlived it"
    code, err, _ = run_to_end("--scenario", str(tmp_path / "three.toml"), "--robots", "3",
                              "--ticks", "300", "--seed", "5", "--inprocess",
                              "--out", str(tmp_path / "launch"))
    assert code == 0, err
    # The same files as launch.py writes, in both modes.
    same_results(tmp_path / "inproc", tmp_path / "launch")
    same_results(tmp_path / "dist", tmp_path / "launch")
    assert (inproc.summary["mode"], dist.summary["mode"]) == ("inprocess", "distributed")
    assert inproc.summary["profile"]["name"] == "default" and inproc.scenario == mine

    # The tables hold what the files hold, and they are the same in both modes.
    assert inproc.same_results(dist)
    assert len(inproc.events) > 0 and inproc.events == dist.events
    assert inproc.trails == dist.trails and inproc.field == dist.field
    assert inproc.robots == dist.robots and len(inproc.robots) == 3
    per_robot, rows = inproc.summary["per_robot"], inproc.robots.rows()
    assert [list(r) for r in rows] == [list(r) for r in per_robot]  # every statistic
    assert all(row[k] == v or (v is None and math.isnan(row[k]))
               for row, r in zip(rows, per_robot) for k, v in r.items())
    kinds = list(inproc.events["event"])
    assert kinds.count("capture") == inproc.totals["captures"]
    assert kinds.count("collision") == inproc.totals["collisions"]
    assert inproc.field.kinds.shape == (60, 60) and inproc.field.conc.dtype == np.uint8
    assert (inproc.field.signed() != 0).sum() == (inproc.field.attractive
                                                 | inproc.field.repulsive).sum() > 0

    loaded = antnav.Run.load(tmp_path / "dist", scenario=mine)
    assert loaded.same_results(dist) and loaded.out == tmp_path / "dist"
    assert [p.name for p in loaded.figures] == ["pheromone.png"]
    loaded.plot(tmp_path / "again.png")
    assert (tmp_path / "again.png").stat().st_size > 1000

    other = antnav.run(**{**args, "seed": 6})
    assert not other.same_results(inproc) and other.out is None


def test_a_run_without_a_folder_keeps_nothing_on_disk(tmp_path, monkeypatch):
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    run = antnav.run(scenario="fig6b", robots=2, ticks=100, seed=1, progress=False)
    assert run.out is None and run.summary["ticks"] == 100 and run.figures == []
    assert list(tmp_path.iterdir()) == []
    run.plot()  # a Figure; nothing on disk
    assert list(tmp_path.iterdir()) == []
    run.plot(tmp_path / "f.png")
    assert (tmp_path / "f.png").is_file()


def test_profiles_and_scenarios_given_as_objects_are_recorded():
    near = apply_overrides(load_profile("default"), {"brain": {"monotony_steps": 200}},
                           name="short-monotony")
    run = antnav.run(scenario="fig6b", robots=2, ticks=300, seed=1, profile=near,
                     progress=False)
    assert run.summary["profile"] == near.record()
    assert run.config["brain"]["monotony_steps"] == 200
    legacy = antnav.run(scenario="fig6b", robots=2, ticks=300, seed=1, profile="legacy",
                        pheromone=False, progress=False)
    assert legacy.summary["profile"]["name"] == "legacy" and not legacy.summary["pheromone"]
    assert legacy.config["world"]["body"]["light_half_distance"] == 200.0


@pytest.mark.parametrize("kwargs, error, needle", [
    ({"robots": 0}, ValueError, "robots must be at least 1, got 0"),
    ({"robots": -1}, ValueError, "robots must be at least 1, got -1"),
    ({"ticks": 2.5}, TypeError, "ticks must be an integer, got 2.5 (float)"),
    ({"ticks": "10"}, TypeError, "ticks must be an integer, got '10' (str)"),
    ({"seed": "1"}, TypeError, "seed must be an integer, got '1' (str)"),
    ({"seed": -5}, ValueError, "seed must be at least 0, got -5"),
    ({"robots": True}, TypeError, "robots must be an integer, got True (bool)"),
    ({"pheromone": "yes"}, ValueError, "pheromone must be True, False, 'on' or 'off', got 'yes'"),
    ({"pheromone": 1}, TypeError, "pheromone must be True, False, 'on' or 'off', got 1 (int)"),
    ({"every": -1}, ValueError, "every must be at least 0, got -1"),
    ({"scenario": "nosuch"}, ScenarioError, "unknown scenario 'nosuch'"),
    ({"profile": "nosuch"}, ProfileError, "unknown profile 'nosuch'"),
    ({"scenario": "fig6b", "robots": 200}, ValueError, "robots=200: the fig6b arena holds"),
    ({"distributed": "no"}, TypeError, "distributed must be True or False, got 'no' (str)"),
    ({"overwrite": 1}, TypeError, "overwrite must be True or False, got 1 (int)"),
])
def test_bad_arguments_raise_with_the_launchers_message(kwargs, error, needle, tmp_path,
                                                        monkeypatch):
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    with pytest.raises(error) as raised:
        antnav.run(**{"ticks": 10, **kwargs}, progress=False)
    assert needle in str(raised.value) and "\n" not in str(raised.value)
    assert "--" not in str(raised.value)  # a Python caller is told of parameters, not flags
    assert list(tmp_path.iterdir()) == []  # nothing left behind


def test_a_swarm_and_bare_configs_run_the_default_profile():
    default = load_profile("default")
    assert Swarm("fig6b", 1, ticks=10).profile == default
    assert (WorldConfig(), BrainConfig(), FieldConfig()) == \
        (default.world, default.brain, default.field)
    assert default.world.body.light_half_distance == 3000.0  # not legacy's 200


def test_tables_type_their_columns_print_and_convert():
    table = Table.from_rows(["robot", "share", "name", "flag"],
                            [(0, 0.5, "a", True), (1, None, "bcd", False)])
    assert [table.records.dtype[c].kind for c in table.columns] == ["i", "f", "U", "b"]
    assert math.isnan(table["share"][1]) and table[1]["name"] == "bcd"
    assert table[["robot", "name"]].columns == ("robot", "name")
    [row] = table[table["robot"] > 0].rows()  # plain Python values
    assert (row["robot"], row["name"], row["flag"]) == (1, "bcd", False)
    assert type(row["robot"]) is int and math.isnan(row["share"])
    assert str(table).splitlines() == ["robot  share  name   flag",
                                       "    0    0.5     a   True",
                                       "    1    nan   bcd  False"]
    assert table == Table.from_rows(table.columns, [(0, 0.5, "a", True), (1, None, "bcd", False)])
    assert table != Table.from_rows(table.columns, [(0, 0.5, "a", True), (1, 0.0, "bcd", False)])
    many = Table.from_rows(["tick"], [(t,) for t in range(25)], (int,))
    assert many.text(limit=2).splitlines()[-1] == "... 23 more rows (25 in all)"
    empty = Table.from_rows(["tick", "robot", "length"], [], (int, int, float))
    assert len(empty) == 0 and empty.records.dtype["length"].kind == "f"
    pandas = pytest.importorskip("pandas")
    frame = table.to_pandas()
    assert isinstance(frame, pandas.DataFrame) and list(frame.columns) == list(table.columns)
    assert frame["name"].tolist() == ["a", "bcd"]


def test_switches_take_numpy_bools_as_the_arm_does():
    run = antnav.run(scenario="fig6b", robots=1, ticks=20, distributed=np.bool_(False),
                     overwrite=np.bool_(False), pheromone=np.bool_(True), progress=False)
    assert run.summary["mode"] == "inprocess" and run.summary["pheromone"] is True



def test_a_distributed_run_without_a_folder_names_none(capfd):
    run = antnav.run(scenario="fig6b", robots=1, ticks=30, distributed=True)
    err = capfd.readouterr().err
    assert run.out is None and "antnav-run-" not in err and "results in" not in err
    assert "done: 30 ticks" in err


def test_a_swarm_shows_itself_in_a_notebook():
    swarm = Swarm("fig6b", 2, ticks=40).step(20)
    html = swarm._repr_html_()
    assert "antnav.Swarm" in html and "20 of 40" in html and "captures" in html
    assert html.count("<tr") >= 2  # the robots' table, a row a robot
