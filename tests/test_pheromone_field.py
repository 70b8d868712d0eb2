"""The pheromone field: the paper's rules (section 3.2), lockstep ordering, duplicates,
evaporation, and the Figure-5-style rendering."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from antnav.base.settings.field_config import FieldConfig
from antnav.pheromone.field import (
    DEDUP_WINDOW,
    KIND_ATTRACTIVE,
    KIND_CODES,
    KIND_NAMES,
    KIND_NONE,
    KIND_REPULSIVE,
    PheromoneField,
    kind_code,
)

A, R = "attractive", "repulsive"


# The tests below count deposits cell by cell (legacy's reading) unless they say otherwise;
# the default profile's "point" has its own tests (readings of the text, at the end).
CELL = {"deposit_increment": "cell"}


def make(width: float = 100.0, height: float = 50.0, **config) -> PheromoneField:
    return PheromoneField(width, height, FieldConfig(**{**CELL, **config}))


class Depositor:
    """Numbers each robot's batches from 0, as robots do."""

    def __init__(self, field: PheromoneField) -> None:
        self.field = field
        self.seq: dict[int, int] = {}

    def __call__(self, tick: int, kind: str, points, robot: int = 0) -> tuple[int, bool]:
        seq = self.seq.get(robot, 0)
        self.seq[robot] = seq + 1
        return self.field.deposit(tick, robot, seq, kind, points)


# ---------------------------------------------------------------------------
# Geometry


def test_grid_shape_and_orientation():
    f = make(95.0, 41.0)  # ceil: 10 columns, 5 rows
    assert (f.rows, f.cols) == (5, 10)
    assert f.kinds.shape == f.conc.shape == (5, 10)
    assert f.kinds.dtype == f.conc.dtype == np.uint8
    assert f.cell_of(0.0, 0.0) == (0, 0)
    assert f.cell_of(25.0, 5.0) == (0, 2)  # column from x
    assert f.cell_of(5.0, 25.0) == (2, 0)  # row from y
    assert f.cell_of(9.999, 19.999) == (1, 0)


def test_points_outside_are_clamped_to_border_cells():
    f = make(100.0, 50.0)
    assert f.cell_of(-30.0, -1e12) == (0, 0)
    assert f.cell_of(100.0, 50.0) == (4, 9)  # the far edge itself
    assert f.cell_of(1e300, 7.0) == (0, 9)
    assert f.cell_of(-math.inf, math.inf) == (4, 0)
    d = Depositor(f)
    assert d(0, A, [(-5.0, -5.0), (-100.0, 3.0), (1e9, 1e9)]) == (2, False)
    assert f.read(-1.0, -1.0, 1) == (A, 1)
    assert f.read(99.0, 49.0, 1) == (A, 1)
    assert f.kinds[0, 0] == KIND_ATTRACTIVE and f.kinds[4, 9] == KIND_ATTRACTIVE


def test_kind_mapping_matches_protocol():
    assert KIND_NAMES == ("none", "attractive", "repulsive")
    for name, code in KIND_CODES.items():
        assert KIND_NAMES[code] == name and kind_code(name) == code
    assert (KIND_NONE, KIND_ATTRACTIVE, KIND_REPULSIVE) == (0, 1, 2)
    with pytest.raises(ValueError):
        kind_code("sticky")


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(-50, 150, allow_nan=False),
                          st.floats(-50, 120, allow_nan=False)), min_size=1, max_size=20))
def test_scalar_and_vectorised_indexing_agree(points):
    f = make(100.0, 50.0)
    flat = {r * f.cols + c for r, c in (f.cell_of(x, y) for x, y in points)}
    assert sorted(flat) == f.cells_of(points).tolist()
    xs, ys = zip(*points)
    kinds, conc = f.read_many(xs, ys, 0)
    assert kinds.shape == conc.shape == (len(points),)
    # The store's plain-Python path for small batches reads the same cells.
    Depositor(f)(0, "attractive", points[::2])
    kinds, conc = f.read_many(xs, ys, 1)
    assert f.read_list(xs, ys, 1) == ([KIND_NAMES[k] for k in kinds.tolist()], conc.tolist())


# ---------------------------------------------------------------------------
# The rules of section 3.2 on worked examples


def test_deposit_on_empty_cell_sets_type_with_concentration_one():
    f = make()
    d = Depositor(f)
    d(0, A, [(5.0, 5.0)])
    d(0, R, [(15.0, 5.0)])
    assert f.read(5.0, 5.0, 1) == (A, 1)
    assert f.read(15.0, 5.0, 1) == (R, 1)
    assert f.read(25.0, 5.0, 1) == ("none", 0)


def test_same_type_increments_and_caps_at_sigma_max():
    f = make()
    d = Depositor(f)
    for tick in range(45):
        d(tick, A, [(5.0, 5.0)])
        d(tick, R, [(15.0, 5.0)])
    assert f.read(5.0, 5.0, 3) == (A, 3)
    assert f.read(5.0, 5.0, 45) == (A, 40)
    assert f.read(15.0, 5.0, 45) == (R, 40)
    assert FieldConfig().sigma_max == 40


def test_cap_at_255_does_not_overflow_uint8():
    f = make(sigma_max=255)
    d = Depositor(f)
    for tick in range(300):
        d(tick, A, [(5.0, 5.0)])
    assert f.read(5.0, 5.0, 300) == (A, 255)


def test_repulsive_replaces_attractive_with_concentration_one():
    f = make()
    d = Depositor(f)
    for tick in range(7):
        d(tick, A, [(5.0, 5.0)])
    assert f.read(5.0, 5.0, 7) == (A, 7)
    d(7, R, [(5.0, 5.0)])
    assert f.read(5.0, 5.0, 8) == (R, 1)
    d(8, R, [(5.0, 5.0)])
    assert f.read(5.0, 5.0, 9) == (R, 2)


def test_attractive_over_repulsive_changes_nothing():
    f = make()
    d = Depositor(f)
    d(0, R, [(5.0, 5.0)])
    d(1, R, [(5.0, 5.0)])
    for tick in range(2, 10):
        d(tick, A, [(5.0, 5.0)])
    assert f.read(5.0, 5.0, 10) == (R, 2)


def test_one_batch_marks_each_distinct_cell_once():
    f = make()
    d = Depositor(f)
    # Ten points, three cells: (0,0) four times, (0,1) five times, (2,3) once.
    points = [(1.0, 1.0), (2.0, 2.0), (9.9, 9.9), (0.0, 0.0),
              (10.0, 0.0), (11.0, 1.0), (12.0, 2.0), (13.0, 3.0), (19.0, 9.0),
              (35.0, 25.0)]
    assert d(0, A, points) == (3, False)
    kinds, conc = f.snapshot()
    assert conc[0, 0] == conc[0, 1] == conc[2, 3] == 1
    assert int(conc.sum()) == 3 and int((kinds == KIND_ATTRACTIVE).sum()) == 3
    assert f.deposits_applied == 1 and f.cells_applied == 3


def test_empty_batch_and_bad_input():
    f = make()
    assert f.deposit(0, 0, 0, A, []) == (0, False)
    with pytest.raises(ValueError):
        f.deposit(0, 0, 1, "none", [(1.0, 1.0)])
    with pytest.raises(ValueError):
        f.deposit(0, 0, 1, A, [(math.nan, 1.0)])
    with pytest.raises(ValueError):
        f.deposit(0, 0, 1, A, [(1.0, 2.0, 3.0)])
    with pytest.raises(ValueError):
        f.read(math.nan, 1.0, 0)
    # A rejected batch did not consume its seq.
    assert f.deposit(0, 0, 1, A, [(1.0, 1.0)]) == (1, False)


# ---------------------------------------------------------------------------
# Lockstep semantics


def test_deposits_of_tick_t_are_visible_at_t_plus_one_only():
    f = make()
    d = Depositor(f)
    assert f.read(5.0, 5.0, 3) == ("none", 0)
    d(3, A, [(5.0, 5.0)])
    assert f.pending == 1
    assert f.read(5.0, 5.0, 3) == ("none", 0)  # same tick: not yet
    d(3, A, [(5.0, 5.0)], robot=1)  # a second robot, same tick, after a reading
    assert f.read(5.0, 5.0, 3) == ("none", 0)
    assert f.read(5.0, 5.0, 4) == (A, 2)
    assert f.pending == 0 and f.horizon == 4


def test_late_batch_is_applied_at_once_and_counted():
    f = make()
    d = Depositor(f)
    f.read(0.0, 0.0, 10)
    d(4, R, [(5.0, 5.0)])
    assert f.late == 1 and f.pending == 0
    assert f.read(5.0, 5.0, 10) == (R, 1)
    f.read(0.0, 0.0, 2)  # a reading for an old tick answers the current state
    assert f.late_reads == 1


def test_commit_all_and_snapshot():
    f = make()
    d = Depositor(f)
    d(5, A, [(5.0, 5.0)])
    kinds, conc = f.snapshot(commit=False)
    assert kinds[0, 0] == KIND_ATTRACTIVE and conc[0, 0] == 1
    assert f.pending == 1 and f.conc[0, 0] == 0  # preview left the field untouched
    assert f.read(5.0, 5.0, 5) == ("none", 0)
    kinds2, conc2 = f.snapshot()
    assert f.pending == 0 and np.array_equal(kinds, kinds2) and np.array_equal(conc, conc2)
    kinds2[0, 0] = 0  # a copy
    assert f.kinds[0, 0] == KIND_ATTRACTIVE
    assert f.horizon == 6
    d(5, A, [(5.0, 5.0)])  # after the commit, tick 5 is past: late
    assert f.late == 1 and f.read(5.0, 5.0, 6) == (A, 2)


# An independent, slow reference of the rules: dicts, math.floor, batches sorted.

def ref_cell(x: float, y: float, cell: float, rows: int, cols: int) -> tuple[int, int]:
    col = min(max(math.floor(x / cell), 0), cols - 1)
    row = min(max(math.floor(y / cell), 0), rows - 1)
    return row, col


def ref_state(batches, upto: int | None, cfg: FieldConfig, rows: int, cols: int) -> dict:
    """Cell -> (kind, conc) after every batch with tick < upto (all when None)."""
    cells: dict[tuple[int, int], tuple[str, int]] = {}
    done = 0

    def evaporate_until(tick: int) -> None:
        nonlocal done
        if cfg.evaporation_rate <= 0:
            return
        every = cfg.evaporation_every
        for _ in range(tick // every - done // every):
            for key, (kind, c) in list(cells.items()):
                c = math.floor(c * (1.0 - cfg.evaporation_rate))
                if c > 0:
                    cells[key] = (kind, c)
                else:  # concentration 0: the cell is empty again
                    del cells[key]
        done = max(done, (tick // every) * every)

    for tick, _robot, _seq, kind, points in sorted(batches, key=lambda b: b[:3]):
        if upto is not None and tick >= upto:
            continue
        evaporate_until(tick)
        for key in {ref_cell(x, y, cfg.cell_size, rows, cols) for x, y in points}:
            old_kind, c = cells.get(key, ("none", 0))
            if old_kind == kind:
                cells[key] = (kind, min(c + 1, cfg.sigma_max))
            elif kind == R or old_kind == "none":
                cells[key] = (kind, 1)
    if upto is not None:
        evaporate_until(upto)
    return cells


coords = st.floats(-20.0, 60.0, allow_nan=False)
batch_st = st.tuples(st.integers(0, 6), st.integers(0, 3), st.sampled_from([A, R]),
                     st.lists(st.tuples(coords, coords), min_size=0, max_size=6))
config_st = st.sampled_from([FieldConfig(**CELL), FieldConfig(sigma_max=3, **CELL),
                             FieldConfig(evaporation_rate=0.5, evaporation_every=2, **CELL),
                             FieldConfig(cell_size=7.0, evaporation_rate=0.3,
                                         evaporation_every=3, **CELL)])


def numbered(raw):
    """Give each robot's batches seqs 0, 1, 2... in generation order."""
    seqs: dict[int, int] = {}
    out = []
    for tick, robot, kind, points in raw:
        seq = seqs.get(robot, 0)
        seqs[robot] = seq + 1
        out.append((tick, robot, seq, kind, points))
    return out


def as_dict(kinds: np.ndarray, conc: np.ndarray) -> dict:
    return {(int(r), int(c)): (KIND_NAMES[kinds[r, c]], int(conc[r, c]))
            for r, c in zip(*np.nonzero(kinds))}


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(batch_st, max_size=30), config_st, st.data())
def test_readings_and_final_field_do_not_depend_on_arrival_order(raw, cfg, data):
    batches = numbered(raw)
    probes = [(5.0, 5.0), (15.0, 25.0), (-3.0, 45.0), (33.0, 12.0), (100.0, 100.0)]
    f = PheromoneField(40.0, 40.0, cfg)
    for tick in range(8):
        # Lockstep: everything of earlier ticks has arrived; this tick's deposits and
        # readings arrive interleaved in any order.
        events = [("read", p) for p in probes] + [("dep", b) for b in batches if b[0] == tick]
        expected = ref_state(batches, tick, cfg, f.rows, f.cols)
        for what, item in data.draw(st.permutations(events)):
            if what == "read":
                row, col = ref_cell(*item, cfg.cell_size, f.rows, f.cols)
                assert f.read(*item, tick) == expected.get((row, col), ("none", 0))
            else:
                t, robot, seq, kind, points = item
                assert f.deposit(t, robot, seq, kind, points)[1] is False
    assert f.late == 0
    # The readings of tick 7 committed everything and evaporated up to tick 7.
    assert as_dict(*f.snapshot()) == ref_state(batches, 7, cfg, f.rows, f.cols)


@settings(max_examples=100, deadline=None)
@given(st.lists(batch_st, max_size=30), config_st, st.randoms(use_true_random=False))
def test_final_field_is_the_same_for_any_arrival_order(raw, cfg, rnd):
    batches = numbered(raw)
    fields = []
    for _ in range(3):
        order = list(batches)
        rnd.shuffle(order)
        f = PheromoneField(40.0, 40.0, cfg)
        for b in order:
            f.deposit(*b)
        fields.append(f.snapshot())
    for kinds, conc in fields[1:]:
        assert np.array_equal(kinds, fields[0][0]) and np.array_equal(conc, fields[0][1])
    assert as_dict(*fields[0]) == ref_state(batches, None, cfg, f.rows, f.cols)


# ---------------------------------------------------------------------------
# Duplicates


def test_duplicate_batches_are_not_applied_twice():
    f = make()
    assert f.deposit(0, 7, 0, A, [(5.0, 5.0), (15.0, 5.0)]) == (2, False)
    assert f.deposit(0, 7, 0, A, [(5.0, 5.0), (15.0, 5.0)]) == (2, True)
    f.read(0.0, 0.0, 1)
    assert f.deposit(0, 7, 0, A, [(5.0, 5.0)]) == (1, True)  # resent after the commit
    assert f.deposit(1, 8, 0, A, [(5.0, 5.0)]) == (1, False)  # another robot's seq 0
    assert f.read(5.0, 5.0, 2) == (A, 2) and f.read(15.0, 5.0, 2) == (A, 1)
    assert f.duplicates == 2 and f.late == 0


def test_out_of_order_seqs_and_bounded_memory():
    f = make()
    for seq in (3, 1, 0, 2):
        assert f.deposit(0, 1, seq, A, [(1.0, 1.0)])[1] is False
    for seq in range(4):
        assert f.deposit(0, 1, seq, A, [(1.0, 1.0)])[1] is True
    seen = f._seen[1]
    assert seen.low == 4 and not seen.above
    # A robot that skips seq 4 forever: memory stays bounded.
    for seq in range(5, 5 + DEDUP_WINDOW + 10):
        f.deposit(1, 1, seq, A, [(1.0, 1.0)])
    assert len(seen.above) <= DEDUP_WINDOW


# ---------------------------------------------------------------------------
# Evaporation


def test_evaporation_is_off_by_default():
    assert FieldConfig().evaporation_rate == 0.0
    f = make()
    d = Depositor(f)
    for tick in range(5):
        d(tick, A, [(5.0, 5.0)])
    assert f.read(5.0, 5.0, 100_000) == (A, 5)
    assert f.evaporations == 0


def test_evaporation_decays_and_empties_cells():
    f = make(evaporation_rate=0.5, evaporation_every=10)
    d = Depositor(f)
    for tick in range(9):
        d(tick, A, [(5.0, 5.0)])
    d(0, R, [(15.0, 5.0)])
    assert f.read(5.0, 5.0, 9) == (A, 9)
    assert f.read(5.0, 5.0, 10) == (A, 4)  # the boundary at tick 10: floor(9 * 0.5)
    assert f.read(15.0, 5.0, 10) == ("none", 0)  # 1 -> 0: type none
    assert f.kinds[0, 1] == KIND_NONE
    assert f.read(5.0, 5.0, 35) == (A, 1)  # 4 -> 2 at tick 20 -> 1 at tick 30
    assert f.read(5.0, 5.0, 40) == ("none", 0)
    assert f.evaporations == 4


def test_evaporation_between_batches_of_one_commit():
    f = make(evaporation_rate=0.5, evaporation_every=10)
    for seq, tick in enumerate([0, 1, 2, 3, 11]):
        f.deposit(tick, 0, seq, A, [(5.0, 5.0)])
    # Ticks 0..3 give 4, the boundary at 10 halves it to 2, tick 11 adds 1.
    assert f.read(5.0, 5.0, 12) == (A, 3)
    f2 = make(evaporation_rate=0.5, evaporation_every=10)
    for seq, tick in enumerate([0, 1, 2, 3, 11]):
        f2.deposit(tick, 0, seq, A, [(5.0, 5.0)])
    f2.commit_all()
    assert f2.conc[0, 0] == 3


def test_long_jump_in_time_is_cheap():
    f = make(evaporation_rate=0.01, evaporation_every=1)
    f.deposit(0, 0, 0, A, [(5.0, 5.0)])
    assert f.read(5.0, 5.0, 10**9) == ("none", 0)


def test_config_validation_and_to_dict():
    assert FieldConfig().to_dict() == {"cell_size": 10.0, "sigma_max": 40,
                                       "evaporation_rate": 0.0, "evaporation_every": 100,
                                       "deposit_increment": "point", "sense_radius": 0.0,
                                       "mark_radius": 0.0}
    for bad in ({"cell_size": 0.0}, {"cell_size": math.nan}, {"sigma_max": 0},
                {"deposit_increment": "points"}, {"sense_radius": -1.0},
                {"sense_radius": math.inf}, {"mark_radius": -0.5}, {"mark_radius": math.nan},
                {"sigma_max": 256}, {"evaporation_rate": -0.1}, {"evaporation_rate": 1.5},
                {"evaporation_every": 0}):
        with pytest.raises(ValueError):
            FieldConfig(**bad)
    with pytest.raises(ValueError):
        PheromoneField(0.0, 10.0)


# ---------------------------------------------------------------------------
# Rendering


def test_render_writes_a_png(tmp_path):
    from antnav.pheromone.render import render_field

    f = make(400.0, 300.0)
    d = Depositor(f)
    for tick in range(60):
        d(tick, A, [(100.0 + 4 * tick, 150.0 + 2 * tick)] * 3)
        d(tick, A, [(100.0 + 4 * tick, 150.0)], robot=1)
    for tick in range(20):
        d(60, R, [(200.0, 100.0 + tick)], robot=2)
    kinds, conc = f.snapshot()
    out = render_field(tmp_path / "maps" / "field.png", kinds, conc, f.cell_size, f.width,
                       f.height, obstacles=[(180.0, 60.0, 220.0, 95.0)],
                       targets=[(100.0, 150.0), (340.0, 270.0, 30.0)], title="test")
    assert out.exists()
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert 5_000 < len(data) < 2_000_000
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert 300 <= width <= 2000 and 200 <= height <= 2000


# ---------------------------------------------------------------------------
# Readings of the text that are options (docs/CONFIG.md)


def test_point_increment_counts_every_point_of_a_batch():
    f = make(deposit_increment="point")
    d = Depositor(f)
    d(0, A, [(5.0, 5.0), (6.0, 5.0), (7.0, 5.0), (15.0, 5.0)])  # 3 points in cell 0, 1 in 1
    assert f.read(5.0, 5.0, 1) == (A, 3)
    assert f.read(15.0, 5.0, 1) == (A, 1)
    d(1, R, [(5.0, 5.0), (6.0, 5.0)])  # repulsive run on attractive: replaces, then adds
    d(1, A, [(15.0, 5.0)] * 50)  # capped at sigma_max
    assert f.read(5.0, 5.0, 2) == (R, 2)
    assert f.read(15.0, 5.0, 2) == (A, 40)
    d(2, A, [(5.0, 5.0)] * 5)  # attractive on repulsive: nothing
    assert f.read(5.0, 5.0, 3) == (R, 2)


def test_cell_increment_counts_a_batch_once():
    f = make(deposit_increment="cell")
    Depositor(f)(0, A, [(5.0, 5.0), (6.0, 5.0), (7.0, 5.0)])
    assert f.read(5.0, 5.0, 1) == (A, 1)


def test_footprint_sensing_reads_the_strongest_cell_repulsive_first():
    f = make(sense_radius=15.0)
    d = Depositor(f)
    d(0, A, [(35.0, 25.0)] * 1)
    for tick in range(1, 4):
        d(tick, A, [(45.0, 25.0)])  # attractive 3 one cell further
    assert f.read(25.0, 25.0, 5) == (A, 1)  # the cell at 45 is 20 from 25: outside 15
    assert f.read(30.0, 25.0, 5) == (A, 3)  # now both centres lie within 15
    d(5, R, [(15.0, 25.0)])
    assert f.read(31.0, 25.0, 6) == (A, 3)  # the repulsive cell's centre is 16 away
    assert f.read(25.0, 25.0, 6) == (R, 1)  # repulsive prevails over the stronger attractive
    assert f.read_list([25.0, 31.0], [25.0, 25.0], 6) == ([R, A], [1, 3])
    kinds, conc = f.read_many([25.0, 31.0], [25.0, 25.0], 6)
    assert kinds.tolist() == [KIND_REPULSIVE, KIND_ATTRACTIVE] and conc.tolist() == [1, 3]
    assert make(sense_radius=15.0).read(-50.0, 500.0, 0) == ("none", 0)  # outside: border cell


def test_a_marking_footprint_marks_every_cell_within_its_radius():
    """mark_radius: a point marks every cell whose centre lies within the radius (and the
    cell under it); per point, a cell covered by two points' discs gets two increments."""
    f = make(mark_radius=12.0, deposit_increment="point")
    d = Depositor(f)
    d(0, A, [(25.0, 25.0)])  # centres within 12: (25, 25) and its four neighbours, 10 away
    f.read(0.0, 0.0, 1)
    kinds, conc = f.snapshot()
    assert {(int(r), int(c)) for r, c in zip(*np.nonzero(conc))} == \
        {(2, 1), (2, 2), (2, 3), (1, 2), (3, 2)}
    d(1, A, [(25.0, 25.0), (35.0, 25.0)])  # the two discs overlap in (2, 2) and (2, 3)
    f.read(0.0, 0.0, 2)
    _, conc = f.snapshot()
    assert conc[2, 2] == 3 and conc[2, 3] == 3 and conc[2, 1] == 2 and conc[2, 4] == 1
    assert f.deposit(3, 9, 0, A, [(25.0, 25.0), (35.0, 25.0)]) == (8, False)  # distinct cells
    once = make(mark_radius=12.0, deposit_increment="cell")  # a batch marks each cell once
    Depositor(once)(0, A, [(25.0, 25.0), (35.0, 25.0)])
    once.read(0.0, 0.0, 1)
    assert once.snapshot()[1].max() == 1 and int((once.snapshot()[1] > 0).sum()) == 8


def test_a_per_point_batch_reports_its_distinct_cells():
    f = make(deposit_increment="point")
    assert f.deposit(0, 0, 0, A, [(5.0, 5.0), (6.0, 5.0), (15.0, 5.0)]) == (2, False)
