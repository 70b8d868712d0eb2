"""Profiles: built-ins, one-line errors, overrides, and runs that record and use every value."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest
from swarm_helpers import ROOT, Launch, alive

from antnav.base.settings import (
    TABLES,
    ProfileError,
    apply_overrides,
    builtin_names,
    load_profile,
)
from antnav.base.settings.brain_config import BodyInfo, BrainConfig
from antnav.base.settings.field_config import FieldConfig
from antnav.base.settings.world_config import BodyConfig, WorldConfig
from antnav.world.results import FIELD_FILE, comparable


def write(tmp_path: Path, text: str, name: str = "p.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_the_built_in_profiles_load_and_spell_out_every_field():
    assert {"default", "legacy", "literal"} <= set(builtin_names())
    for name in builtin_names():
        profile = load_profile(name)
        assert profile.name == name and profile.source == f"built-in {name}"
        # Every field written out: a later change of a dataclass default cannot change what a
        # named profile runs. A field added to a config class must be given a value here. The
        # default profile is those defaults, and writes none (its own test below).
        if name == "default":
            continue
        text = (ROOT / "antnav" / "profiles" / f"{name}.toml").read_text()
        data = tomllib.loads(text)
        for table, cls in TABLES.items():
            fields = {f.name for f in dataclasses.fields(cls)} - {"body"}
            missing = fields - set(data.get(table, {}))
            assert not missing, f"{name}.toml [{table}] does not spell out {sorted(missing)}"


def test_a_bare_config_is_the_default_profile_and_its_values_have_one_home():
    default = load_profile("default")
    assert (WorldConfig(), BodyConfig(), BrainConfig(), FieldConfig()) == (
        default.world, default.body, default.brain, default.field)
    # The values where the default profile differs from legacy (docs/CONFIG.md).
    assert default.body.light_half_distance == 3000.0
    assert (default.brain.monotony_turn_window, default.brain.monotony_replace_scope,
            default.brain.replacement, default.brain.capture_replacement) == (
        0, "negative", "parents", "least_similar")
    assert (default.brain.collision_speed, default.brain.capture_speed) == ("none", "none")
    assert default.field.deposit_increment == "point"
    # Each earlier default, kept as a profile, is the next one's changes apart: the first
    # search's two changes from first-search to second-search, and the speed-and-arena
    # stage's one (no speed evaluation) from second-search to default.
    first, second = load_profile("first-search"), load_profile("second-search")
    assert first.body.light_half_distance == 1500.0 and first.brain.capture_replacement == ""
    assert apply_overrides(first, {"body": {"light_half_distance": 3000.0},
                                   "brain": {"capture_replacement": "least_similar"}}
                           ).values_hash() == second.values_hash()
    assert apply_overrides(second, {"brain": {"collision_speed": "none",
                                              "capture_speed": "none"}}
                           ).values_hash() == default.values_hash()
    # What a brain assumes of its body when no world told it: the default profile's body.
    assert BodyInfo() == BodyInfo.from_wire(BodyConfig().announce())
    # Types as the fields declare them, whatever the TOML wrote (35.0, not 35).
    assert isinstance(BodyConfig().radius, float) and BodyConfig().sensor_directions == (
        90.0, 45.0, 10.0, -10.0, -45.0, -90.0, 180.0, 180.0)


def test_each_default_is_written_once_beside_its_field():
    # A bare config class is the default profile, and the default profile's file names no
    # value: the field's default is the only place one is written.
    default = load_profile("default")
    assert (default.world, default.brain, default.field) == (WorldConfig(), BrainConfig(),
                                                             FieldConfig())
    text = (ROOT / "antnav" / "profiles" / "default.toml").read_text()
    assert set(tomllib.loads(text)) == {"name", "description"}
    for cls in (WorldConfig, BodyConfig, BrainConfig, FieldConfig, BodyInfo):
        assert all(f.default is not dataclasses.MISSING or
                   f.default_factory is not dataclasses.MISSING
                   for f in dataclasses.fields(cls)), cls.__name__


def test_legacy_is_the_reconstruction_before_the_first_search():
    legacy = load_profile("legacy")
    assert legacy.brain.replacement == "least_similar"
    assert legacy.brain.monotony_turn_window == 50 and legacy.brain.monotony_steps == 1500
    assert legacy.body.light_half_distance == 200.0 and legacy.body.min_speed == 0.5
    assert legacy.world.capture_radius == 50.0 and legacy.field.cell_size == 10.0


def test_unset_keys_take_the_defaults_and_ints_may_be_floats(tmp_path):
    path = write(tmp_path, 'name = "mine"\n[body]\nradius = 30\n[brain]\nmonotony_steps = 900\n')
    profile = load_profile(path)
    assert profile.name == "mine" and profile.source == str(path.resolve())
    assert profile.body.radius == 30.0 and isinstance(profile.body.radius, float)
    assert profile.brain.monotony_steps == 900
    assert profile.brain.population == load_profile("legacy").brain.population
    assert load_profile(write(tmp_path, "", "empty.toml")).name == "empty"


@pytest.mark.parametrize("text, needles", [
    ("[brian]\npopulation = 3\n", ["unknown table [brian]", "did you mean [brain]"]),
    ("colour = 3\n", ["unknown key 'colour'", "[world]"]),
    ("[brain]\nmutaton_rate = 0.1\n", ["[brain]", "'mutaton_rate'",
                                       "did you mean 'mutation_rate'"]),
    ("[brain]\nzzz = 1\n", ["[brain]", "'zzz'", "known: population"]),
    ("[world]\nbody = 1\n", ["[world]", "'body'", "[body] table"]),
    ("[brain]\npopulation = 1.5\n", ["[brain] population = 1.5", "expected an integer"]),
    ("[brain]\npopulation = true\n", ["[brain] population = true", "expected an integer"]),
    ("[body]\nradius = false\n", ["[body] radius = false", "expected a number"]),
    ('[brain]\nmutation_rate = "x"\n', ["[brain] mutation_rate", "expected a number"]),
    ('[body]\nsensor_directions = [1, "a"]\n', ["[body] sensor_directions",
                                                "expected an array of numbers"]),
    ("[brain]\nreplacement = 3\n", ["[brain] replacement = 3", "expected a string"]),
    ("[brain]\nmutation_rate = 1.5\n", ["[brain] mutation_rate = 1.5", "must lie in [0, 1]"]),
    ('[brain]\nreplacement = "best"\n', ["[brain] replacement", "least_similar, parents"]),
    ("[pheromone]\nsigma_max = 300\n", ["[pheromone] sigma_max = 300", "[1, 255]"]),
    ("[brain\n", ["not valid TOML"]),
    ("name = 3\n", ["name must be a string"]),
    ("brain = 3\n", ["brain must be a table"]),
])
def test_every_bad_profile_is_one_line_naming_file_table_and_key(tmp_path, text, needles):
    path = write(tmp_path, text)
    with pytest.raises(ProfileError) as err:
        load_profile(path)
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith(str(path.resolve()))
    for needle in needles:
        assert needle in message, message


def test_unknown_profiles_name_the_built_ins_or_the_missing_file(tmp_path):
    with pytest.raises(ProfileError, match="built-in ones are calibrated, default, "
                                           "first-search, legacy, literal, pheromone, "
                                           "second-search"):
        load_profile("nosuch")
    with pytest.raises(ProfileError, match="no such profile file"):
        load_profile(tmp_path / "nosuch.toml")


def test_an_old_profile_name_is_refused_naming_the_new_one(tmp_path):
    with pytest.raises(ProfileError) as refused:
        load_profile("issue12")
    assert str(refused.value) == "issue12: that profile is now called first-search"
    # A file of that name is a file like any other: only the built-in name is refused.
    (tmp_path / "issue12").write_text('name = "mine"\n')
    assert load_profile(tmp_path / "issue12").name == "mine"


@pytest.mark.parametrize("command, flag", [
    (["launch.py", "--inprocess", "--ticks", "1"], "--profile"),
    (["-m", "antnav.experiments", "reproduce", "table4", "--seeds", "2"], "--profile"),
    (["-m", "antnav.experiments", "calibrate"], "--base"),
])
def test_every_command_refuses_an_old_profile_name_in_one_line(tmp_path, command, flag):
    done = subprocess.run([sys.executable, *command, flag, "issue12",
                           "--out", str(tmp_path / "out")],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert (done.returncode, done.stderr) == (
        2, f"error: {flag} issue12: that profile is now called first-search\n")
    assert not (tmp_path / "out").exists()  # refused before anything was written


def test_overrides_replace_values_with_the_same_checks():
    legacy = load_profile("legacy")
    variant = apply_overrides(legacy, {"brain": {"monotony_steps": 1000},
                                       "body": {"min_speed": 1}}, name="v")
    assert variant.name == "v" and variant.brain.monotony_steps == 1000
    assert variant.body.min_speed == 1.0
    assert variant.brain.population == legacy.brain.population  # the rest untouched
    assert legacy.brain.monotony_steps == 1500                   # and the base unchanged
    assert variant.values_hash() != legacy.values_hash()
    assert apply_overrides(legacy, {}).values_hash() == legacy.values_hash()
    for bad, needle in (({"brain": {"monotony_steps": 1.5}}, "expected an integer"),
                        ({"brian": {}}, "unknown table [brian]"),
                        ({"pheromone": {"cel_size": 5}}, "did you mean 'cell_size'"),
                        ({"brain": {"mutation_rate": -1}}, "must lie in [0, 1]")):
        with pytest.raises(ProfileError, match="^variant 'x': ") as err:
            apply_overrides(legacy, bad, where="variant 'x'")
        assert needle in str(err.value)


def test_to_dict_holds_every_value_and_to_toml_loads_back(tmp_path):
    profile = apply_overrides(load_profile("legacy"), {"world": {"capture_radius": 60}})
    d = profile.to_dict()
    assert set(d) == {"name", "description", "source", "world", "body", "brain", "pheromone"}
    assert d["world"]["capture_radius"] == 60.0 and "body" not in d["world"]
    assert d["body"] == dataclasses.asdict(profile.body)
    again = load_profile(write(tmp_path, profile.to_toml()))
    assert again.values() == profile.values()
    assert again.values_hash() == profile.values_hash()


# -- runs -------------------------------------------------------------------------

# A value in every component that a 400-tick run feels: the world's capture radius, the body's
# start speed, the robots' monotony timer, the store's cell size.
CHANGED = """name = "changed"
description = "every component changed"
[world]
capture_radius = 70
[body]
start_speed = 3.0
[brain]
monotony_steps = 150
[pheromone]
cell_size = 20
"""


def launch(*args: str, timeout: float = 120.0) -> tuple[int, str]:
    run = Launch(*args)
    try:
        code, _, err = run.wait(timeout=timeout)
    finally:
        run.close()
    time.sleep(0.1)
    assert not [pid for pid in run.seen_children if alive(pid)], "a child outlived the run"
    return code, err


def summary_of(out: Path) -> dict:
    s = json.loads((out / "summary.json").read_text())
    s.pop("rejections", None)
    return s


def test_a_run_records_its_profile_and_uses_it_in_every_process(tmp_path):
    path = write(tmp_path, CHANGED)
    profile = load_profile(path)
    common = ("--scenario", "fig6b", "--robots", "3", "--ticks", "400", "--seed", "2",
              "--profile", str(path))
    code, err = launch(*common, "--inprocess", "--out", str(tmp_path / "inproc"))
    assert code == 0, err
    assert "profile changed" in err
    inproc = summary_of(tmp_path / "inproc")
    assert inproc["profile"] == {"name": "changed", "source": str(path.resolve()),
                                 "hash": profile.values_hash()}
    values = json.loads(json.dumps(profile.values()))
    config = inproc["config"]
    assert set(config) == {"world", "brain", "pheromone"}
    assert config["world"] == {**values["world"], "body": values["body"]}
    assert config["brain"] == values["brain"] and config["pheromone"] == values["pheromone"]

    # Distributed: the world, the store and the robots (through world/info) each took the
    # profile; a component on its defaults would change the events.
    code, err = launch(*common, "--out", str(tmp_path / "dist"))
    assert code == 0, err
    dist = summary_of(tmp_path / "dist")
    assert dist["mode"] == "distributed"
    assert comparable(dist) == comparable(inproc)
    for name in ("events.csv", FIELD_FILE):
        assert (tmp_path / "dist" / name).read_text() == (tmp_path / "inproc" / name).read_text()
    assert json.loads((tmp_path / "dist" / FIELD_FILE).read_text())["rows"] == 30  # 600 / 20

    code, err = launch(*common[:-2], "--inprocess", "--profile", "legacy",
                       "--out", str(tmp_path / "legacy"))
    assert code == 0, err
    legacy = summary_of(tmp_path / "legacy")
    assert legacy["profile"]["name"] == "legacy"
    assert legacy["totals"] != inproc["totals"]  # the profile changed what happened


def test_the_launcher_fits_the_profiles_body_into_the_arena(tmp_path):
    big = write(tmp_path, "[body]\nradius = 90\n")
    for profile, code, needle in ((str(big), 2, "the fig6b arena holds 9 robots (a 90 d.u. body"),
                                  ("default", 0, "done: 1 ticks")):
        done = subprocess.run([sys.executable, str(ROOT / "launch.py"), "--scenario", "fig6b",
                               "--robots", "12", "--ticks", "1", "--inprocess", "--profile",
                               profile, "--out", str(tmp_path / "out")],
                              cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert done.returncode == code and needle in done.stderr, done.stderr


@pytest.mark.parametrize("arg, needle", [("nosuch", "unknown profile 'nosuch'"),
                                         ("BAD", "[brain] mutation_rate")])
def test_a_bad_profile_is_one_line_and_exit_2_before_anything_starts(tmp_path, arg, needle):
    bad = write(tmp_path, "[brain]\nmutation_rate = 2\n")
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, str(ROOT / "launch.py"), "--profile",
                           str(bad) if arg == "BAD" else arg, "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and needle in done.stderr, done.stderr
    assert not out.exists()  # nothing started, nothing written
