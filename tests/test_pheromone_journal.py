"""The store's durability: snapshot + append-only log bring back exactly the acknowledged field."""

from __future__ import annotations

import random
import shutil

import numpy as np
import pytest

from antnav.base.protocol import (
    ATTRACTIVE,
    REPULSIVE,
    Deposit,
    DepositAck,
    Keys,
    PheromoneQuery,
    encode,
)
from antnav.base.settings.field_config import FieldConfig
from antnav.pheromone.field import PheromoneField
from antnav.pheromone.journal import SNAPSHOT_FILE, FieldJournal, JournalConfig, JournalError
from antnav.pheromone.store import PheromoneStore


def _store(folder, config=JournalConfig(), field_config=FieldConfig()):
    field = PheromoneField(300, 200, field_config)
    journal = FieldJournal(folder, field, config)
    journal.load()
    return PheromoneStore(field, Keys(), journal=journal), journal


def _traffic(store: PheromoneStore, ticks: range, rng: random.Random, robots: int = 3,
             acked: list | None = None) -> None:
    """A lockstep-like pattern: each robot reads for the tick, then deposits a batch or two."""
    for tick in ticks:
        store.world_at(tick)
        for robot in range(robots):
            store.handle_read(encode(PheromoneQuery(tick=tick, robot=robot,
                                                    x=rng.uniform(0, 300),
                                                    y=rng.uniform(0, 200))))
            for k in range(rng.randint(0, 2)):
                kind = ATTRACTIVE if rng.random() < 0.7 else REPULSIVE
                pts = [(rng.uniform(-10, 310), rng.uniform(-10, 210)) for _ in range(5)]
                d = Deposit(tick=tick, robot=robot, seq=tick * 8 + k, kind=kind, points=pts)
                DepositAck.from_wire(store.handle_deposit(encode(d)))
                if acked is not None:
                    acked.append(d)


def _same(a: PheromoneField, b: PheromoneField) -> None:
    ka, ca = a.snapshot(commit=False)
    kb, cb = b.snapshot(commit=False)
    assert np.array_equal(ka, kb) and np.array_equal(ca, cb)
    assert a.horizon == b.horizon and a.pending == b.pending
    assert a.stats() == b.stats()


@pytest.mark.parametrize("snapshot_every", [10_000, 37])
def test_a_killed_store_comes_back_with_exactly_the_acknowledged_field(tmp_path, snapshot_every):
    config = JournalConfig(snapshot_every=snapshot_every)
    store, _ = _store(tmp_path / "a", config)
    _traffic(store, range(0, 120), random.Random(3))
    # "Kill": what reached the files at this moment, without close(), is all a restart gets.
    shutil.copytree(tmp_path / "a", tmp_path / "b")
    revived, journal = _store(tmp_path / "b", config)
    _same(store.field, revived.field)
    assert journal.replayed > 0
    # Both go on identically, and the revived one keeps recording.
    _traffic(store, range(120, 200), random.Random(4))
    _traffic(revived, range(120, 200), random.Random(4))
    _same(store.field, revived.field)
    again, _ = _store(tmp_path / "b", config)
    _same(store.field, again.field)


def test_resent_batches_after_a_restart_are_not_applied_twice(tmp_path):
    store, _ = _store(tmp_path)
    acked: list[Deposit] = []
    _traffic(store, range(50), random.Random(5), acked=acked)
    revived, _ = _store(tmp_path)
    before = revived.field.stats()["deposits_applied"]
    for d in acked[-10:]:  # robots that never saw their acks resend
        assert DepositAck.from_wire(revived.handle_deposit(encode(d))).duplicate
    assert revived.field.stats()["deposits_applied"] == before
    assert revived.field.duplicates == store.field.duplicates + 10


def test_a_record_torn_by_the_kill_is_cut_off(tmp_path):
    store, journal = _store(tmp_path)
    _traffic(store, range(30), random.Random(6))
    log_file = journal._log_path(journal.gen)
    whole = log_file.read_bytes()
    log_file.write_bytes(whole + b"\x96\xa1d\x05")  # the start of a record, no more
    revived, j2 = _store(tmp_path)
    assert j2.torn_bytes == 4
    _same(store.field, revived.field)
    assert log_file.read_bytes()[:len(whole)] == whole


def test_a_clean_stop_leaves_a_snapshot_and_an_empty_log(tmp_path):
    store, journal = _store(tmp_path)
    _traffic(store, range(40), random.Random(7))
    journal.close()
    revived, j2 = _store(tmp_path)
    assert j2.replayed == 0
    _same(store.field, revived.field)


def test_state_folders_that_do_not_fit_give_an_error_naming_the_file(tmp_path):
    store, journal = _store(tmp_path)
    _traffic(store, range(10), random.Random(8))
    journal.close()
    other = PheromoneField(300, 200, FieldConfig(cell_size=20.0))
    with pytest.raises(JournalError, match=SNAPSHOT_FILE + ".*another field"):
        FieldJournal(tmp_path, other).load()
    (tmp_path / SNAPSHOT_FILE).write_bytes(b"\x00garbage\xff" * 10)
    with pytest.raises(JournalError, match=SNAPSHOT_FILE):
        FieldJournal(tmp_path, PheromoneField(300, 200)).load()


def test_a_corrupt_log_record_is_an_error_not_a_silent_loss(tmp_path):
    store, journal = _store(tmp_path)
    _traffic(store, range(10), random.Random(9))
    log_file = journal._log_path(journal.gen)
    data = bytearray(log_file.read_bytes())
    data[0:1] = b"\x93"  # a different array length: the records no longer line up
    log_file.write_bytes(bytes(data) + b"\x92\xa1x\x01")
    with pytest.raises(JournalError, match="field-log-0"):
        FieldJournal(tmp_path, PheromoneField(300, 200)).load()


@pytest.mark.parametrize("robots", [4, 40])  # the store's plain-Python and numpy paths
def test_one_batched_read_equals_each_robot_reading_for_itself(tmp_path, robots):
    """pheromone/read_all: the world asks every robot's reading of a tick at
    once; the answers, the commits and the journal must be those of one read per robot."""
    from antnav.pheromone.store import SMALL_BATCH

    assert (robots <= SMALL_BATCH) == (robots == 4)
    from antnav.base.protocol import (
        PheromoneBatchQuery,
        PheromoneBatchReading,
        PheromoneReading,
        ProtocolError,
    )

    rng = random.Random(11)
    single, _ = _store(tmp_path / "single")
    batched, _ = _store(tmp_path / "batched")
    for tick in range(60):
        xs = [rng.uniform(-20, 320) for _ in range(robots)]
        ys = [rng.uniform(-20, 220) for _ in range(robots)]
        single.world_at(tick)
        each = [PheromoneReading.from_wire(single.handle_read(encode(PheromoneQuery(
            tick=tick, robot=r, x=xs[r], y=ys[r])))) for r in range(robots)]
        batch = PheromoneBatchReading.from_wire(batched.handle_read_all(encode(
            PheromoneBatchQuery(tick=tick, robots=list(range(robots)), x=xs, y=ys))))
        assert batch.kinds == [r.kind for r in each]
        assert batch.concentrations == [r.concentration for r in each]
        kinds = [rng.choice([ATTRACTIVE, REPULSIVE]) for _ in range(robots)]
        for store in (single, batched):
            for r in range(robots):
                store.handle_deposit(encode(Deposit(tick=tick, robot=r, seq=tick * 8,
                                                    kind=kinds[r],
                                                    points=[(xs[r] + 3, ys[r] - 2)])))
    cells = single.field.snapshot(commit=False), batched.field.snapshot(commit=False)
    assert all(np.array_equal(a, b) for a, b in zip(*cells))
    revived, _ = _store(tmp_path / "batched")  # its commits are journaled too
    _same(batched.field, revived.field)
    with pytest.raises(ProtocolError):
        batched.handle_read_all(encode(PheromoneBatchQuery(tick=1, robots=[0], x=[1.0, 2.0],
                                                           y=[1.0])))
