"""Calibration: only the pheromone-off arm runs, it resumes, and the distance is as specified."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from antnav.base.settings import ProfileError, apply_overrides, load_profile
from antnav.experiments.calibrate import (
    FLOOR,
    RENAMED_VARIANTS,
    VARIANTS_FOLDER,
    declared_choice,
    distance,
    distance_spread,
    load_variants,
    paper_scaled,
    pheromone_choice,
    readings_off_the_text,
    render,
    summarise,
)
from antnav.experiments.curves import BIN, mean_curve
from antnav.experiments.paper import TABLES
from antnav.experiments.runner import is_done, plan

ROOT = Path(__file__).resolve().parents[1]
SCALE = "0.002"  # 300, 80 and 100 ticks: seconds for 18 runs

VARIANTS = """
[[variant]]
name = "short-timer"
reading = "3.1.3.1.3: 'a long time' read as 100 steps"
[variant.brain]
monotony_steps = 100

[[variant]]
name = "fast"
reading = "speeds from 1.0"
[variant.body]
min_speed = 1.0
"""


def calibrate(out: Path, variants: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "antnav.experiments", "calibrate", "--variants",
                           str(variants), "--seeds", "2", "--scale", SCALE, "--jobs", "2",
                           "--out", str(out), *extra],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def calibration(tmp_path_factory):
    out = tmp_path_factory.mktemp("calibration")
    variants = out / "variants.toml"
    variants.write_text(VARIANTS)
    done = calibrate(out, variants)
    assert done.returncode == 0, done.stderr
    return out, variants, done


def test_only_the_pheromone_off_arm_runs_and_is_reported(calibration):
    out, _, done = calibration
    summaries = sorted(out.glob("variants/*/runs/*/*/summary.json"))
    assert len(summaries) == 3 * 3 * 2  # base + 2 variants, 3 tables, 2 seeds
    for path in summaries:
        s = json.loads(path.read_text())
        assert s["pheromone"] is False and path.parent.name.startswith("off-seed")
    assert not list(out.glob("variants/*/runs/*/on-*"))
    report = (out / "calibration.md").read_text()
    assert "pheromone on" not in report.lower() and "| on" not in report
    assert "pheromone off = 18 runs" in done.stderr


def test_the_report_holds_every_variant_with_its_nine_cells_and_distance(calibration):
    out, _, _ = calibration
    doc = json.loads((out / "calibration.json").read_text())
    results = doc["variants"]
    assert {r["name"] for r in results} == {"base", "short-timer", "fast"}
    distances = [r["distance"] for r in results]
    assert distances == sorted(distances)
    for r in results:
        ours, paper = {}, {}
        for table in TABLES:
            ticks = doc["tables"][table]["ticks"]
            assert ticks == round(TABLES[table].ticks * float(SCALE))
            for column in ("collisions", "captures", "monotony"):
                values = [json.loads((out / "variants" / r["name"] / "runs" / table /
                                      f"off-seed{seed:02d}" / "summary.json").read_text()
                                     )["totals"][column] for seed in (1, 2)]
                cell = r["cells"][table][column]
                assert cell["values"] == values
                assert cell["mean"] == pytest.approx(sum(values) / 2)
                assert cell["paper_scaled"] == pytest.approx(
                    TABLES[table].mean(False, column) * ticks / TABLES[table].ticks)
                ours[(table, column)], paper[(table, column)] = cell["mean"], cell["paper_scaled"]
        assert r["distance"] == pytest.approx(distance(ours, paper))
    report = (out / "calibration.md").read_text()
    for r in results:
        assert f"| {r['name']} | {r['distance']:.3f} ± {r['distance_sd']:.3f} |" in report
        assert r["distance_sd"] == distance_spread(r["cells"])
        # The learning test of every run's final rule bases, per table.
        for table in TABLES:
            assert len(r["learning"][table]["learnt"]) == 2
            assert r["diagnostics"][table]["test_random"] == pytest.approx(
                sum(r["learning"][table]["random"]) / 2)
    assert "By the declared rule" in report
    assert "paper (scaled)" in report and "short-timer" in report
    assert "3.1.3.1.3: 'a long time' read as 100 steps" in report
    assert "Learning curves" in report
    profile = load_profile(out / "variants" / "short-timer" / "profile.toml")
    assert profile.brain.monotony_steps == 100  # the variant's whole profile, ready to promote


def test_calibration_resumes_and_reruns_only_changed_variants(calibration):
    out, variants, _ = calibration
    again = calibrate(out, variants)
    assert again.returncode == 0, again.stderr
    assert "resuming: 18 of 18 runs already done" in again.stderr
    variants.write_text(VARIANTS.replace("min_speed = 1.0", "min_speed = 1.5"))
    changed = calibrate(out, variants, "--only", "fast")
    assert changed.returncode == 0, changed.stderr
    # --only keeps the base; only the changed variant's 6 runs are redone.
    assert "resuming: 6 of 12 runs already done" in changed.stderr
    assert "fast: table2 off seed 1" in changed.stderr and "base:" not in changed.stderr
    # The report still shows every variant whose runs are on disk.
    results = json.loads((out / "calibration.json").read_text())["variants"]
    assert {r["name"] for r in results} == {"base", "short-timer", "fast"}
    assert all(r["distance"] is not None for r in results)


def test_a_run_is_done_only_under_the_same_profile_values(calibration):
    out, _, _ = calibration
    legacy = load_profile("legacy")
    spec = plan(["table4"], 1, float(SCALE), out / "variants" / "base", legacy,
                arms=(False,))[0]
    assert is_done(spec)
    other = apply_overrides(legacy, {"brain": {"mutation_rate": 0.03}})
    assert not is_done(plan(["table4"], 1, float(SCALE), out / "variants" / "base", other,
                            arms=(False,))[0])


def test_learning_curves_count_every_event_of_a_run(calibration):
    out, _, _ = calibration
    run = out / "variants" / "base" / "runs" / "table2" / "off-seed01"
    totals = json.loads((run / "summary.json").read_text())["totals"]
    ticks = round(TABLES["table2"].ticks * float(SCALE))
    curve = mean_curve([run], ticks)
    for column in ("collisions", "captures", "monotony", "intact_trails"):
        counted = sum(rate * (end - start) / BIN
                      for rate, (start, end) in zip(curve.rates[column], curve.bins))
        assert counted == pytest.approx(totals[column])


def test_the_distance_on_a_worked_example():
    # Three cells: a factor 2 above the paper, exactly the paper, and 0 events (floored to
    # 0.5) against a paper of 2: (ln 2 + 0 + ln 4) / 3 = ln 8 / 3 = ln 2.
    ours = {("t", "a"): 20.0, ("t", "b"): 7.0, ("t", "c"): 0.0}
    paper = {("t", "a"): 10.0, ("t", "b"): 7.0, ("t", "c"): 2.0}
    assert FLOOR == 0.5
    assert distance(ours, paper) == pytest.approx(math.log(2))
    assert distance(paper, paper) == 0.0
    # The paper's means scaled to our iterations: Table 2 off at a third of 150,000.
    assert paper_scaled("table2", 50_000)["captures"] == pytest.approx((446 + 489 + 548) / 9)


def test_the_distance_spread_is_the_spread_of_resampled_seeds():
    # One cell, two seeds at 10 and 40 events against a paper of 20: a resampling takes
    # (10, 10), (40, 40) or a mix (25), so the distance is ln 2 (twice), or ln(5/4).
    cells = {"t": {"a": {"values": [10.0, 40.0], "paper_scaled": 20.0}}}
    spread = distance_spread(cells)
    assert 0 < spread < math.log(2)
    assert distance_spread({"t": {"a": {"values": [7.0, 7.0], "paper_scaled": 20.0}}}) == 0.0
    assert distance_spread({"t": {"a": {"values": [7.0], "paper_scaled": 20.0}}}) is None
    assert distance_spread(cells) == spread  # a fixed generator: the figure repeats


def _result(name: str, d: float, sd: float, ratios: list[float]) -> dict:
    return {"name": name, "distance": d, "distance_sd": sd,
            "diagnostics": {f"table{i}": {"test_ratio": r} for i, r in enumerate(ratios, 2)}}


def test_the_declared_rule_prefers_robots_that_learn_among_variants_within_the_noise():
    closest = _result("closest", 0.40, 0.02, [0.5, 3.0, 2.0])
    seeking = _result("seeking", 0.42, 0.02, [2.5, 2.2, 4.0])  # 0.02 < hypot(0.02, 0.02)
    far = _result("far", 0.60, 0.02, [9.0, 9.0, 9.0])  # learns most, but far off the paper
    chosen, near = declared_choice([closest, seeking, far])
    assert chosen is seeking and [r["name"] for r in near] == ["closest", "seeking"]
    # Learning scores (the smallest ratio over the tables) within 0.1: the lower distance.
    level = _result("level", 0.41, 0.02, [0.55, 1.0, 1.0])
    assert declared_choice([closest, level])[0] is closest
    assert declared_choice([]) == (None, [])


def test_bad_variants_exit_2_with_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[[variant]]\nname = "x"\n[variant.brain]\nmonotony_stepz = 3\n')
    done = calibrate(tmp_path / "out", bad)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1
    assert "variant 'x'" in done.stderr and "did you mean 'monotony_steps'" in done.stderr
    bad.write_text(VARIANTS)
    done = calibrate(tmp_path / "out", bad, "--only", "nosuch")
    assert done.returncode == 2 and "--only nosuch: no such variant" in done.stderr


def test_every_variants_file_of_the_searches_loads():
    files = sorted(VARIANTS_FOLDER.glob("*.toml"))
    assert len(files) >= 9 and not [f for f in files if f.is_symlink()]
    for f in files:
        assert len(load_variants(f, load_profile("default"))) > 1, f


@pytest.mark.parametrize("old", sorted(RENAMED_VARIANTS))
def test_an_old_variants_file_name_is_refused_naming_the_new_one(tmp_path, old):
    new = RENAMED_VARIANTS[old]
    assert not (VARIANTS_FOLDER / old).exists() and (VARIANTS_FOLDER / new).is_file()
    given = f"antnav/experiments/variants/{old}"
    done = subprocess.run([sys.executable, "-m", "antnav.experiments", "calibrate",
                           "--variants", given, "--out", str(tmp_path / "out")],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert (done.returncode, done.stderr) == (
        2, f"error: --variants {given}: that file is now called "
           f"antnav/experiments/variants/{new}\n")
    assert not (tmp_path / "out").exists()  # refused before anything was written
    # Elsewhere the name is a file like any other: a missing one cannot be read.
    with pytest.raises(ProfileError, match="cannot read"):
        load_variants(tmp_path / old, load_profile("default"))


def test_a_variant_names_a_built_in_arena_and_its_runs_take_the_built_in(tmp_path):
    from antnav.experiments.sweep import plan_sweep
    from antnav.world.scenario import BUILTIN_SCENARIOS

    # fig6a-learnable's arena is the built-in itself, not a copy of it beside the file.
    variants = {v.name: v for v in load_variants(VARIANTS_FOLDER / "fig6a-learnable.toml",
                                                 load_profile("default"))}
    small = variants["small-obstacle"]
    assert small.scenarios["table3"] is BUILTIN_SCENARIOS["fig6a-small-obstacle"]
    assert variants["circling-acted+small-obstacle"].scenarios == small.scenarios
    assert variants["circling"].scenarios == {}
    # Its runs name the built-in and carry no arena of their own (none travels to a worker).
    specs = plan_sweep(["table3"], seeds=1, first_seed=1, arms="off", profile=small.profile,
                       out=tmp_path, arenas=small.scenarios)
    assert [(s.table, s.scenario, s.arena) for s in specs] == [
        ("table3", "fig6a-small-obstacle", None)]


def test_a_variant_with_a_missing_run_is_listed_last_as_failed(calibration, tmp_path):
    out, variants, _ = calibration
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    base = load_profile("legacy")
    chosen = load_variants(variants, base)
    specs = {v.name: plan(list(TABLES), 2, float(SCALE), copy / "variants" / v.name,
                          v.profile, arms=(False,), variant=v.name) for v in chosen}
    lost = specs["short-timer"][0]
    (lost.out / "summary.json").unlink()
    results = summarise(chosen, specs, {lost.label: "RuntimeError: boom"})
    assert [r["name"] for r in results][-1] == "short-timer"
    failed = results[-1]
    assert failed["distance"] is None and failed["failed"] == {lost.label: "RuntimeError: boom"}
    assert all(r["distance"] is not None for r in results[:-1])
    report = render({"variants": results, "tables": json.loads(
        (out / "calibration.json").read_text())["tables"], "timing": {
        "runs": 18, "skipped": 0, "ran": 18, "wall_time_s": 1.0}, "base": base.record(),
        "seeds": 2, "first_seed": 1, "scale": float(SCALE)}, chosen, specs)
    assert "| short-timer | **failed** |" in report and "RuntimeError: boom" in report


PHEROMONE_VARIANTS = """
[[variant]]
name = "cell-20"
reading = "3.2: +1 per distinct cell, 20 d.u. cells"
[variant.pheromone]
deposit_increment = "cell"
cell_size = 20.0
"""


def test_the_pheromone_stage_runs_the_on_arm_against_the_papers_on_arm_cells(tmp_path):
    variants = tmp_path / "pheromone.toml"
    variants.write_text(PHEROMONE_VARIANTS)
    done = calibrate(tmp_path, variants, "--arm", "on")
    assert done.returncode == 0, done.stderr
    summaries = sorted(tmp_path.glob("variants/*/runs/*/*/summary.json"))
    assert len(summaries) == 2 * 3 * 2 and not list(tmp_path.glob("variants/*/runs/*/off-*"))
    assert all(json.loads(p.read_text())["pheromone"] is True for p in summaries)
    doc = json.loads((tmp_path / "calibration.json").read_text())
    assert doc["arm"] == "on"
    for r in doc["variants"]:
        for table in TABLES:
            ticks = doc["tables"][table]["ticks"]
            assert r["cells"][table]["captures"]["paper_scaled"] == pytest.approx(
                TABLES[table].mean(True, "captures") * ticks / TABLES[table].ticks)
    report = (tmp_path / "calibration.md").read_text()
    assert "pheromone-on arm" in report and "Learning curves (pheromone on)" in report
    assert "pheromone off" not in report.lower()
    # The pheromone stage's own rule: within the noise, the fewest readings off the text.
    cell = next(r for r in doc["variants"] if r["name"] == "cell-20")
    assert readings_off_the_text(cell) == 1
    chosen, near = pheromone_choice(doc["variants"])
    assert f"By the declared rule (docs/research/pheromone-readings.md): " \
           f"**{chosen['name']}**" in report


def test_the_pheromone_rule_prefers_the_text_within_the_noise():
    def result(name, d, sd, **pheromone):
        return {"name": name, "distance": d, "distance_sd": sd,
                "overrides": {"pheromone": pheromone} if pheromone else {}}
    text = result("base", 0.545, 0.02)  # 0.025 above the closest: within sqrt(2) x 0.02
    closer = result("cell-s35", 0.52, 0.02, deposit_increment="cell", sense_radius=35.0)
    one_off = result("cell", 0.53, 0.02, deposit_increment="cell", cell_size=20.0)
    far = result("far", 0.70, 0.01)
    assert pheromone_choice([closer, one_off, text, far])[0] is text
    assert pheromone_choice([closer, one_off, far])[0] is one_off  # 1 off beats 2 off
    text["distance"] = 0.60  # outside the noise of the closest: not a candidate
    assert pheromone_choice([closer, one_off, text])[0] is one_off


ARENA = """
name = "fig6a-narrow"
width = 1000.0
height = 600.0
robots = 5
ticks = 40000

[[obstacles]]
x0 = 490.0
y0 = 250.0
x1 = 510.0
y1 = 350.0

[[targets]]
x = 360.0
y = 300.0

[[targets]]
x = 640.0
y = 300.0
"""

ARENA_VARIANTS = """
[[variant]]
name = "narrow"
reading = "Figure 6(a) is lost: a narrower obstacle"
[variant.scenarios]
table3 = "narrow.toml"
"""


def test_tables_restricts_the_runs_and_a_variant_can_replace_a_tables_arena(tmp_path):
    (tmp_path / "narrow.toml").write_text(ARENA)
    variants = tmp_path / "arenas.toml"
    variants.write_text(ARENA_VARIANTS)
    # --arena sets the arena of every variant that names none (the base here, which would
    # otherwise run Table 3 in fig6a-wide); the variant keeps its own.
    done = calibrate(tmp_path / "out", variants, "--tables", "table3", "--arena", "table3=fig6a")
    assert done.returncode == 0, done.stderr
    out = tmp_path / "out"
    summaries = {p.relative_to(out).parts[1]: json.loads(p.read_text())
                 for p in out.glob("variants/*/runs/*/*/summary.json")}
    # Table 3 alone, two seeds per variant; the variant's runs in its own arena.
    assert sorted(p.parts[-2] for p in out.glob("variants/*/runs/*/*")) == ["table3"] * 4
    assert {p.relative_to(out).parts[1]: json.loads(p.read_text())["scenario"]
            for p in out.glob("variants/*/runs/*/*/summary.json")} == \
        {"base": "fig6a", "narrow": "fig6a-narrow"}
    doc = json.loads((out / "calibration.json").read_text())
    assert list(doc["tables"]) == ["table3"]
    for r in doc["variants"]:
        assert list(r["cells"]) == ["table3"]
        ours = {("table3", c): r["cells"]["table3"][c]["mean"] for c in ("collisions",
                                                                         "captures", "monotony")}
        scaled = {k: r["cells"]["table3"][k[1]]["paper_scaled"] for k in ours}
        assert r["distance"] == pytest.approx(distance(ours, scaled))
    report = (out / "calibration.md").read_text()
    assert "arm of Table 3 is run" in report and "T3 arena `fig6a-narrow`" in report
    assert summaries  # the arena file was read relative to the variants file
    bad = tmp_path / "bad.toml"
    bad.write_text(ARENA_VARIANTS.replace("table3 =", "table9 ="))
    done = calibrate(tmp_path / "bad-out", bad, "--tables", "table3")
    assert done.returncode == 2 and "scenarios: no table 'table9'" in done.stderr
    done = calibrate(tmp_path / "bad-out", variants, "--tables", "table5")
    assert done.returncode == 2 and "--tables" in done.stderr
