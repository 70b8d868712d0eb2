"""antnav.sweep(): the runs it plans, the summaries it returns, resuming, and a light import."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import antnav
from antnav.base.settings import load_profile
from antnav.experiments.paper import TABLES
from antnav.experiments.sweep import plan_sweep

ROOT = Path(__file__).resolve().parents[1]


def test_importing_antnav_loads_no_numerics_and_sweep_is_exported_lazily():
    code = ("import sys, antnav\n"
            "heavy = ('numpy', 'numba', 'dask', 'distributed', 'scipy', 'matplotlib')\n"
            "print(sorted(m for m in heavy if m in sys.modules))\n"
            "sweep = antnav.sweep\n"
            "print(sweep.__module__, sorted(m for m in heavy if m in sys.modules))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ["[]", "antnav.experiments.sweep []"]
    assert "sweep" in antnav.__all__
    with pytest.raises(AttributeError, match="no attribute 'nosuch'"):
        antnav.nosuch  # noqa: B018


def test_a_sweep_returns_every_run_in_plan_order_and_resumes(tmp_path):
    result = antnav.sweep(["table4"], seeds=2, scale=0.004, out=tmp_path, jobs=2,
                          progress=None)
    labels = [r.label for r in result]
    assert labels == ["table4 on  seed 1", "table4 off seed 1", "table4 on  seed 2",
                      "table4 off seed 2"]
    for run in result.runs:
        on_disk = json.loads((run.out / "summary.json").read_text())
        assert run.summary == on_disk and run.totals == on_disk["totals"]
        assert run.out == tmp_path / "runs" / "table4" / (
            f"{'on' if run.spec.pheromone else 'off'}-seed{run.spec.seed:02d}")
        assert on_disk["ticks"] == round(TABLES["table4"].ticks * 0.004)
        assert on_disk["profile"] == load_profile("default").record()
        assert not run.resumed and run.error is None
    assert result.failed == {} and result.timing["ran"] == 4
    again = antnav.sweep(["table4"], seeds=2, scale=0.004, out=tmp_path, progress=None)
    assert all(r.resumed for r in again.runs) and again.timing["ran"] == 0
    assert [r.summary for r in again.runs] == [r.summary for r in result.runs]
    # The same table, but for each run's status.
    assert list(result["status"]) == ["ran"] * 4 and list(again["status"]) == ["resumed"] * 4
    same = [c for c in result.columns if c != "status"]
    assert again[same] == result[same]


def test_a_sweep_over_a_scenario_with_its_own_robots_ticks_and_seeds(tmp_path):
    from antnav.world.scenario import BUILTIN_SCENARIOS, scenario_to_toml

    arena = tmp_path / "square.toml"
    arena.write_text(scenario_to_toml(BUILTIN_SCENARIOS["fig6b"]).replace(
        'name = "fig6b"', 'name = "square"'))
    result = antnav.sweep(scenarios=["fig6a", arena], seeds=[3, 7], arms=["off"], robots=2,
                          ticks=40, profile="legacy", out=tmp_path / "out", jobs=1,
                          progress=None)
    assert [(r.spec.table, r.spec.seed) for r in result.runs] == [
        ("fig6a", 3), ("fig6a", 7), ("square", 3), ("square", 7)]
    for run in result.runs:
        assert run.summary["robots"] == 2 and run.summary["ticks"] == 40
        assert run.summary["pheromone"] is False
        assert run.summary["profile"]["name"] == "legacy"
    # The file's arena travels with its runs; the built-in's does not need to.
    assert result.runs[0].spec.arena is None and result.runs[2].spec.arena is not None
    assert (tmp_path / "out" / "runs" / "square" / "scenario.toml").exists()
    arena.write_text(arena.read_text().replace("width = 600", "width = 700"))
    with pytest.raises(ValueError, match="holds another arena named 'square'"):
        plan_sweep(scenarios=[arena], seeds=1, out=tmp_path / "out")


def test_profiles_by_name_get_a_folder_and_a_label_each(tmp_path):
    legacy, default = load_profile("legacy"), load_profile("default")
    specs = plan_sweep(["table2", "table3"], seeds=1, arms=("off",),
                       profile={"a": legacy, "b": default}, scale=0.01, out=tmp_path)
    assert [s.label for s in specs] == ["a: table2 off seed 1", "a: table3 off seed 1",
                                        "b: table2 off seed 1", "b: table3 off seed 1"]
    assert specs[0].out == tmp_path / "a" / "runs" / "table2" / "off-seed01"
    assert [s.profile for s in specs] == [legacy, legacy, default, default]


@pytest.mark.parametrize("kwargs, message", [
    ({"tables": ["table9"]}, "no table 'table9'"),
    ({"arms": ["maybe"]}, "arms must be True, False, 'on' or 'off'"),
    ({"seeds": 0}, "at least 1"),
    ({"seeds": [1, 1]}, "seeds must be distinct"),
    ({"scale": 0}, "scale"),
])
def test_bad_arguments_are_one_line_errors(kwargs, message, tmp_path):
    with pytest.raises(ValueError, match=message):
        plan_sweep(**{"out": tmp_path, **kwargs})


def test_a_tables_arena_can_be_replaced_and_a_bad_one_is_one_line(tmp_path):
    # reproduce --arena table3=fig6a-small-obstacle: the table's robots, length and folders,
    # another arena; the other tables as they were.
    plain = plan_sweep(["table3", "table4"], seeds=1, scale=0.01, out=tmp_path)
    moved = plan_sweep(["table3", "table4"], seeds=1, scale=0.01, out=tmp_path,
                       arenas={"table3": "fig6a-small-obstacle"})
    assert [s.scenario for s in plain] == ["fig6a-wide", "fig6a-wide", "fig6b", "fig6b"]
    assert [s.scenario for s in moved] == ["fig6a-small-obstacle"] * 2 + ["fig6b"] * 2
    assert [(s.out, s.robots, s.ticks) for s in moved] == \
        [(s.out, s.robots, s.ticks) for s in plain]
    # A file that borrows a built-in's name with other geometry is run as the file says.
    from antnav.world.scenario import load_scenario, scenario_to_toml

    borrowed = tmp_path / "fig6a.toml"
    borrowed.write_text(scenario_to_toml(load_scenario("fig6a-small-obstacle"))
                        .replace('name = "fig6a-small-obstacle"', 'name = "fig6a"'))
    kept = plan_sweep(["table3"], seeds=1, out=tmp_path, arenas={"table3": borrowed})
    assert kept[0].scenario == "fig6a" and kept[0].arena == load_scenario(borrowed)
    assert plain[0].arena is None and moved[0].arena is None  # built-ins travel by name
    with pytest.raises(ValueError, match="arenas: no table 'table9'"):
        plan_sweep(["table3"], seeds=1, out=tmp_path, arenas={"table9": "fig6a"})
    for arena, says in (("table3=nosuch", "--arena arenas.table3"), ("table3", "TABLE=SCENARIO")):
        done = subprocess.run([sys.executable, "-m", "antnav.experiments", "reproduce", "table3",
                               "--seeds", "2", "--scale", "0.01", "--out", str(tmp_path / "x"),
                               "--arena", arena], capture_output=True, text=True)
        assert done.returncode == 2 and says in done.stderr, done.stderr
        assert "Traceback" not in done.stderr and not (tmp_path / "x" / "runs").exists()


def test_another_sweep_into_a_folder_is_refused_and_a_row_never_loads_another_run(tmp_path):
    """The same call resumes; another (here: other ticks) would replace the runs an earlier
    result describes: refused unless asked, and then the old result's rows refuse to load
    the new runs rather than misreport them."""
    asked = dict(scenarios=["fig6b"], seeds=[300], arms=("on",), robots=2, out=tmp_path,
                 progress=None)
    first = antnav.sweep(ticks=120, **asked)
    assert antnav.sweep(ticks=120, **asked).timing["ran"] == 0  # the same call: resumed
    with pytest.raises(FileExistsError, match=r"holds another sweep \(its fig6b on  seed 300 "
                                              r"has ticks 120, not 60\); give overwrite=True"):
        antnav.sweep(ticks=60, **asked)
    assert first.load(0).summary["ticks"] == 120  # nothing was touched
    second = antnav.sweep(ticks=60, overwrite=True, **asked)
    assert second.load(0).summary["ticks"] == 60
    with pytest.raises(antnav.RunFolderError, match="holds another run than this row's"):
        first.load(0)


def test_without_out_each_sweep_has_a_folder_of_its_own(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    asked = dict(scenarios=["fig6b"], seeds=[300], arms=("off",), robots=1, progress=None)
    a, b = antnav.sweep(ticks=40, **asked), antnav.sweep(ticks=30, **asked)
    folders = {r.out.parents[2] for r in (*a.runs, *b.runs)}
    assert len(folders) == 2 and all(f.parent == Path("runs") for f in folders)
    assert a.load(0).summary["ticks"] == 40 and b.load(0).summary["ticks"] == 30



def test_a_sweep_takes_an_arena_built_in_python_and_refuses_an_empty_list(tmp_path):
    arena = antnav.Scenario("two-targets", 600, 600,
                            targets=[antnav.Target(150, 300), antnav.Target(450, 300)])
    result = antnav.sweep(scenarios=[arena], seeds=[300], arms=("off",), robots=2, ticks=50,
                          out=tmp_path, progress=None)
    assert result.load(0).summary["scenario"] == "two-targets"
    with pytest.raises(ValueError, match="scenarios must name at least one scenario"):
        antnav.sweep(scenarios=[], seeds=1, out=tmp_path / "none", progress=None)
    with pytest.raises(TypeError, match=r"scenarios\[0\] must be a name, a file or a Scenario"):
        antnav.sweep(scenarios=[3], seeds=1, out=tmp_path / "bad", progress=None)


GRID = dict(scenarios=["fig6b"], seeds=[300], arms=("on",), robots=[2, 3], ticks=100,
            values={"brain.population": [50, 100]}, jobs=2, progress=None)


def test_a_grid_sweeps_the_product_in_folders_of_its_own_and_resumes(tmp_path):
    result = antnav.sweep(out=tmp_path, **GRID)
    assert len(result) == 4 and result.timing["ran"] == 4
    assert [(r.robots, r["brain.population"]) for r in result] == [
        (2, 50), (2, 100), (3, 50), (3, 100)]
    records = json.loads((tmp_path / "sweep.json").read_text())["runs"]
    for run, record in zip(result.runs, records):
        robots, population = run.spec.robots, run.spec.profile.brain.population
        assert run.out == (tmp_path / f"robots={robots},brain.population={population}"
                           / "runs" / "fig6b" / "on-seed300")
        assert run.summary["robots"] == robots
        assert run.summary["config"]["brain"]["population"] == population
        assert run.summary["profile"]["hash"] == run.spec.profile.values_hash()
        assert record["grid"] == {"robots": robots, "brain.population": population}
        assert f"[robots={robots}, brain.population={population}]" in run.label
    frame = result.to_pandas()
    assert frame.groupby(["robots", "brain.population"]).size().tolist() == [1] * 4
    again = antnav.sweep(out=tmp_path, **GRID)
    assert again.timing["ran"] == 0 and all(r.resumed for r in again.runs)
    other = {**GRID, "values": {"brain.population": [50, 80]}}
    with pytest.raises(FileExistsError, match="holds another sweep"):
        antnav.sweep(out=tmp_path, **other)


@pytest.mark.parametrize("kwargs, error, message", [
    ({"robots": [2, "3"]}, TypeError, r"robots\[1\] must be an integer"),
    ({"ticks": []}, ValueError, "ticks must hold at least one value"),
    ({"robots": [2, 2]}, ValueError, "robots must be distinct"),
    ({"values": {"population": [1]}}, ValueError, "'population' must be TABLE.FIELD"),
    ({"values": {"brain.population": 50}}, TypeError, "must be a list of values"),
    ({"values": {"brain.nosuch": [1]}}, ValueError, r"values\['brain.nosuch'\]\[0\]"),
    ({"tables": ["table4"], "robots": [2, 3]}, ValueError, "a list sweeps scenarios' runs"),
    ({"every": -1}, ValueError, "every must be at least 0"),
])
def test_a_bad_grid_is_a_one_line_error_naming_the_parameter(kwargs, error, message,
                                                             tmp_path):
    asked = {"scenarios": ["fig6b"], "seeds": 1, "out": tmp_path, **kwargs}
    with pytest.raises(error, match=message):
        plan_sweep(**asked)


def test_every_gives_one_tidy_series_over_the_sweep(tmp_path):
    asked = dict(scenarios=["fig6b"], seeds=[300, 301], arms=("on",), robots=[1, 2],
                 ticks=60, every=20, jobs=2, progress=None, out=tmp_path)
    result = antnav.sweep(**asked)
    series = result.series()
    assert series.columns[:9] == ("label", "table", "scenario", "seed", "arm", "profile",
                                  "variant", "robots", "ticks")
    assert series.columns[9:] == antnav.Run.load(result.runs[0].out).series.columns
    for run in result.runs:
        own = antnav.Run.load(run.out).series
        assert run.summary["series_every"] == 20 and own is not None
        rows = series[series["label"] == run.label]
        assert rows[list(own.columns)] == own
        assert set(rows["robots"]) == {run.spec.robots} and set(rows["seed"]) == {run.spec.seed}
    assert len(series) == sum(len(r.load().series) for r in result.runs)
    # A run kept without its series is not the run asked for: not reused.
    plain = plan_sweep(scenarios=["fig6b"], seeds=[300], arms=("on",), robots=1, ticks=60,
                       out=tmp_path / "robots=1")
    from antnav.experiments.runner import is_done

    assert not is_done(plain[0]) and is_done(result.runs[0].spec)
    with pytest.raises(FileExistsError, match="has every 20, not 0"):
        antnav.sweep(**{**asked, "every": 0})
    with pytest.raises(ValueError, match="kept no series"):
        antnav.sweep(scenarios=["fig6b"], seeds=[300], arms=("on",), robots=1, ticks=20,
                     out=tmp_path / "none", progress=None).series()
