"""compare's counting on hand-made experiments whose every expected figure is known by hand."""

from pathlib import Path

import pytest

from antnav.experiments import compare, learning
from antnav.experiments.learning import RunTest, Score
from antnav.experiments.paper import COLUMNS, TABLES

SEEDS = range(1, 6)
TICKS = {"table2": 150_000, "table3": 40_000, "table4": 50_000}  # the paper's lengths
LOW, HIGH = [10, 11, 12, 13, 14], [20, 21, 22, 23, 24]  # every HIGH above every LOW
MIXED_A, MIXED_B = [10, 12, 14, 16, 18], [11, 13, 15, 17, 19]  # interleaved: no effect


def _write_run(out: Path, table: str, pheromone: bool, seed: int, totals: dict,
               scenario: str | None = None) -> Path:
    import json

    run = out / "runs" / table / f"{'on' if pheromone else 'off'}-seed{seed:02d}"
    run.mkdir(parents=True)
    (run / "summary.json").write_text(json.dumps({
        "complete": True, "pheromone": pheromone, "seed": seed,
        "scenario": scenario or TABLES[table].scenario,
        "profile": {"name": "handmade"}, "ticks": TICKS[table], "totals": totals}))
    return run


def _score(open_captures: int) -> Score:
    none = {"open": 0, "wall": 0, "corridor": 0}
    return Score({**none, "open": open_captures}, {k: None for k in none}, dict(none))


def _write_learning(run: Path, seed: int, pairs: list[tuple[int, int]]) -> None:
    """Robots 0, 1, ...: (final rule base's captures, its random rule base's), open trials."""
    import json

    robots = list(range(len(pairs)))
    test = RunTest(run, "x", seed, 1000, robots,
                   {1000: {r: _score(a) for r, (a, _) in zip(robots, pairs)}},
                   {r: _score(b) for r, (_, b) in zip(robots, pairs)}, _score(24))
    (run / learning.LEARNING_FILE).write_text(json.dumps(test.to_dict()))


def _experiment(out: Path, columns: dict[tuple[str, str], tuple[list, list]],
                learn: dict[bool, list[list[tuple[int, int]]]] | None = None) -> Path:
    """``columns``: (table, column) -> (off values, on values) per seed; every other column
    is the same on both arms (no effect). ``learn``: per arm, per seed, Table 2's robots."""
    for table in ("table2", "table3", "table4"):
        for pheromone in (False, True):
            for i, seed in enumerate(SEEDS):
                totals = {}
                for column in COLUMNS:
                    off, on = columns.get((table, column), (MIXED_A, MIXED_A))
                    totals[column] = (on if pheromone else off)[i]
                run = _write_run(out, table, pheromone, seed, totals)
                if learn and table == "table2":
                    _write_learning(run, seed, learn[pheromone][i])
    return out


def _row(text: str, start: str) -> list[str]:
    line = next(line for line in text.splitlines() if line.startswith(start))
    return [c.strip() for c in line.strip().strip("|").split("|")]


def test_headline_effects_and_collision_rises_are_counted_exactly(tmp_path):
    two = _experiment(tmp_path / "two", {
        ("table2", "captures"): (LOW, HIGH),        # up, p 0.008: held
        ("table3", "captures"): (HIGH, LOW),        # down, significant: the wrong way
        ("table4", "captures"): (MIXED_A, MIXED_B),  # up 7 %, not significant
        ("table3", "mean_distance"): (HIGH, LOW),   # down, significant: held
        ("table4", "mean_distance"): (LOW, HIGH),   # up, significant: the wrong way
        ("table2", "collisions"): (MIXED_A, MIXED_B),  # up, not significant
        ("table3", "collisions"): (LOW, HIGH),      # up, significant: counted
        ("table4", "collisions"): (HIGH, LOW),      # down: not a rise
    })
    five = _experiment(tmp_path / "five", {
        ("table2", "captures"): (LOW, HIGH), ("table3", "captures"): (LOW, HIGH),
        ("table4", "captures"): (LOW, HIGH), ("table3", "mean_distance"): (HIGH, LOW),
        ("table4", "mean_distance"): (HIGH, LOW),
        ("table2", "collisions"): (LOW, HIGH), ("table4", "collisions"): (LOW, HIGH),
    })
    text = compare.render([compare.load_experiment(two), compare.load_experiment(five)])
    assert _row(text, "| headline effects")[1:] == ["2", "5"]
    assert _row(text, "| collisions up")[1:] == ["Table 3", "Table 2, 4"]
    # One column's cells: off → on (increment), p; the paper's increment beside.
    capture = _row(text, "| 2 (`fig4`) | Capture |")
    assert capture[2:5] == ["+35.9 %", "12.0 → 22.0 (+83.3 %)", "0.008"]  # 2/C(10,5)
    no_effect = _row(text, "| 4 (`fig6b`) | Capture |")
    assert no_effect[3] == "14.0 → 15.0 (+7.1 %)" and float(no_effect[4]) > 0.05


def test_the_distance_row_is_calibrates_distance_of_each_arm(tmp_path):
    import math

    from antnav.experiments.paper import TABLES

    # Every cell of the off arm at exactly the paper's off mean, but Table 2's collisions at
    # e times it: one cell of nine at |ln| = 1. The on arm at half the paper's on means.
    columns = {}
    for table in TABLES:
        for c in ("collisions", "captures", "monotony"):
            off = [TABLES[table].mean(False, c)] * 5
            if (table, c) == ("table2", "collisions"):
                off = [v * math.e for v in off]
            columns[(table, c)] = (off, [TABLES[table].mean(True, c) / 2] * 5)
    out = _experiment(tmp_path / "d", columns)
    text = compare.render([compare.load_experiment(out)])
    assert _row(text, "| distance to the paper")[1] == f"{1 / 9:.3f}; {math.log(2):.3f}"


def test_the_learning_row_pairs_each_robot_with_its_own_random_rule_base(tmp_path):
    # Off arm: robot r of seed s starts at s + r random captures and gains 11..20 (all
    # different, all positive): Wilcoxon's exact two-sided p is 2 / 2^10; every run's learnt
    # total is above every run's random total: Mann-Whitney's is 2 / C(10, 5).
    off = [[(s + r + 10 + 2 * (s - 1) + r + 1, s + r) for r in (0, 1)] for s in SEEDS]
    # On arm: every robot's final rule base scores what its random one did.
    on = [[(s + r, s + r) for r in (0, 1)] for s in SEEDS]
    out = _experiment(tmp_path / "learn", {}, {False: off, True: on})
    text = compare.render([compare.load_experiment(out)])
    cells = _row(text, "| learning test, pheromone off")[1].split("; ")
    assert cells[0] == f"5.43 ({2 / 2 ** 10:.3f}, {2 / 252:.3f})"  # 190 / 35 captures
    assert cells[1:] == ["—", "—"]
    on_cells = _row(text, "| learning test, pheromone on")[1].split("; ")
    assert on_cells[0] == "1.00 (1.000, 1.000)"  # no robot differs from its random rule base
    # The random rule bases' spread per robot: 1, 2, 2, 3, ..., 5, 6.
    assert _row(text, "| random rule bases")[1] == "3.5 ± 1.6 (1–6); —; —"


def test_paired_test_in_words_matches_the_hand_count(tmp_path):
    pairs = [(12, 2), (5, 5), (9, 3)]
    run = _write_run(tmp_path, "table2", False, 1, {c: 0 for c in COLUMNS})
    _write_learning(run, 1, pairs)
    test = RunTest.from_dict(run, __import__("json").loads(
        (run / learning.LEARNING_FILE).read_text()))
    assert learning.robot_pairs([test]) == pairs
    assert learning.robot_pairs([test], "wall") == [(0, 0)] * 3
    line = learning.paired_line([test])
    assert line.startswith("per robot learnt 8.7, random 3.3 ± 1.5 (range 2–5), "
                           "median learnt − random +6.0")
    # Two non-zero differences (10, 6), both positive: exact p = 2 / 2^2.
    assert line.endswith(f"p {0.5:.3g} (Wilcoxon signed-rank, 3 robots)")


@pytest.mark.parametrize("values", [[(3, 3), (3, 3)]])
def test_ties_everywhere_give_p_one(values):
    from antnav.experiments.stats import paired
    assert paired(values).p == 1.0 and paired(values).median_difference == 0.0


def test_a_table_run_in_another_arena_is_named_in_the_labels(tmp_path):
    # reproduce --arena table3=fig6a-small-obstacle: the folder is still table3's, summary.json
    # records the arena; compare names it beside the profile and in the table's rows.
    paper = _experiment(tmp_path / "paper", {})
    moved = tmp_path / "moved"
    for pheromone in (False, True):
        for i, seed in enumerate(SEEDS):
            _write_run(moved, "table3", pheromone, seed, {c: MIXED_A[i] for c in COLUMNS},
                       scenario="fig6a-small-obstacle")
    text = compare.render([compare.load_experiment(paper), compare.load_experiment(moved)])
    assert _row(text, "| table |")[3:] == ["`handmade` (seeds 1–5): off → on", "p",
                                            "`handmade` (seeds 1–5, Table 3 in "
                                            "`fig6a-small-obstacle`): off → on", "p"]
    assert _row(text, "| 3 (`fig6a-small-obstacle`, `fig6a-wide`) | Capture |")[3:] == \
        ["14.0 → 14.0 (+0.0 %)", "1.000", "14.0 → 14.0 (+0.0 %)", "1.000"]
    assert _row(text, "| 2 (`fig4`) | Capture |")[5:] == ["—", "—"]  # no Table 2 runs there
