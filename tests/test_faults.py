"""Processes that die mid-run: the store and the world are restarted and nothing is lost."""

from __future__ import annotations

import csv
import json
import os
import re
import signal
from collections import Counter

import pytest
from swarm_helpers import (
    Launch,
    alive,
    kill_all,
    load_summary,
    start_module,
    ticks_done,
    wait_until,
)

from antnav.base.transport import free_port
from antnav.world.checkpoint import CHECKPOINT_FILE
from antnav.world.checkpoint import load as load_world_checkpoint
from antnav.world.results import FIELD_FILE, comparable


def _kill(pid: int) -> None:
    os.kill(pid, signal.SIGKILL)


def test_killing_the_store_twice_loses_and_doubles_nothing(tmp_path):
    """Lockstep runs are deterministic, so 'nothing lost, nothing applied twice' means: the
    field, events and summary equal those of an undisturbed (in-process) run of the seed."""
    common = ("--robots", "3", "--ticks", "2500", "--seed", "4", "--checkpoint-every", "500")
    launch = Launch(*common, "--out", str(tmp_path / "dist"))
    for at in (500, 1500):
        assert wait_until(lambda at=at: ticks_done(tmp_path / "dist") >= at, 60)
        pid = launch.pid_of("pheromone")
        assert pid is not None
        _kill(pid)
        assert wait_until(lambda pid=pid: (launch.pid_of("pheromone") or pid) != pid, 20)
    code, err = launch.finish()
    assert code == 0, err
    assert err.count("the pheromone store died") == 2

    inproc = Launch(*common, "--inprocess", "--out", str(tmp_path / "inproc"))
    code, err = inproc.finish()
    assert code == 0, err
    a, b = load_summary(tmp_path / "dist"), load_summary(tmp_path / "inproc")
    for s in (a, b):
        s.pop("rejections", None)  # counted by the world server only
    assert comparable(a) == comparable(b)
    assert (tmp_path / "dist" / FIELD_FILE).read_text() == \
        (tmp_path / "inproc" / FIELD_FILE).read_text()
    assert (tmp_path / "dist" / "events.csv").read_text() == \
        (tmp_path / "inproc" / "events.csv").read_text()
    store_log = (tmp_path / "dist" / "logs" / "pheromone.log").read_text()
    assert store_log.count("resumed the field from") == 2


def _events(out) -> list[tuple[int, int, str]]:
    with open(out / "events.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["tick", "robot", "event"]
    return [(int(t), int(r), e) for t, r, e in rows[1:]]


def test_a_killed_world_is_restarted_from_its_checkpoint_and_the_run_finishes(tmp_path):
    out = tmp_path / "run"
    launch = Launch("--robots", "3", "--ticks", "3000", "--seed", "2", "--checkpoint-every",
                    "500", "--every", "250", "--out", str(out))
    assert wait_until(lambda: ticks_done(out) >= 1000, 60)
    partial = load_summary(out)
    assert partial["partial"] and not partial["complete"]
    pid = launch.pid_of("world")
    _kill(pid)
    code, err = launch.finish()
    assert code == 0, err
    assert "the world died" in err
    summary = load_summary(out)
    assert summary["complete"] and not summary["partial"] and summary["ticks"] == 3000
    resumed = summary["resumed_from_tick"]
    assert resumed >= 1000 and resumed % 500 == 0
    # The logs hold each event once: the rows after the checkpoint were cut, then rewritten.
    events = _events(out)
    assert [t for t, _, _ in events] == sorted(t for t, _, _ in events)
    counts = Counter(e for _, _, e in events)
    totals = summary["totals"]
    assert counts["collision"] == totals["collisions"]
    assert counts["capture"] == totals["captures"]
    assert counts["monotony"] == totals["monotony"]
    # Every robot kept going against the new world, none was left behind.
    assert [r["ticks"] for r in summary["per_robot"]] == [3000, 3000, 3000]
    # The series too holds each tick once, and its last rows are the totals.
    with open(out / "series.csv", newline="") as f:
        series = list(csv.DictReader(f))
    assert [int(r["tick"]) for r in series] == [t for t in range(250, 3001, 250) for _ in "abc"]
    last = [r for r in series if r["tick"] == "3000"]
    assert sum(int(r["captures"]) for r in last) == totals["captures"]
    # The resumed world is the same run: its id went through the checkpoint, so robots that
    # restart later may still resume their rule bases.
    run = load_world_checkpoint(out / CHECKPOINT_FILE)["run"]
    assert {json.loads(p.read_text())["run"] for p in (out / "robots").glob("robot-*.json")} \
        == {run}


def test_a_killed_world_is_resumed_and_the_run_is_the_undisturbed_one(tmp_path):
    """SIGKILL of the world mid-run (lockstep fig6b, 3 robots): the launcher restarts it
    with --resume; it replays its physics log, the store goes back to the field of the
    checkpoint's tick and the robots to their brains of that tick, so summary, events,
    trails and field equal an in-process run of the seed."""
    common = ("--robots", "3", "--scenario", "fig6b", "--ticks", "2000", "--seed", "300")
    out = tmp_path / "dist"
    launch = Launch(*common, "--checkpoint-every", "200", "--out", str(out))
    try:
        assert wait_until(lambda: ticks_done(out) >= 800, 60)
        pid = launch.pid_of("world")
        assert pid is not None
        _kill(pid)
        code, err = launch.finish()
    finally:
        launch.close()
    assert code == 0, err
    assert "the world died" in err
    a = load_summary(out)
    resumed = a.pop("resumed_from_tick")
    assert resumed >= 800 and resumed % 200 == 0
    logs = {p.name: p.read_text() for p in (out / "logs").glob("*.log")}
    # Unless the world died between writing its checkpoint and sending that tick's Senses
    # (then nobody had gone past it), the store and every robot went back to its tick.
    if "the field is back to that tick" in logs["pheromone.log"]:
        for rid in range(3):
            assert f"went back to its checkpoint of tick {resumed}" in logs[f"robot-{rid}.log"]

    inproc = Launch(*common, "--inprocess", "--out", str(tmp_path / "inproc"))
    code, err = inproc.finish()
    assert code == 0, err
    b = load_summary(tmp_path / "inproc")
    for s in (a, b):
        s.pop("rejections", None)  # counted by the world server only
    assert comparable(a) == comparable(b)
    for name in (FIELD_FILE, "events.csv", "trails.csv"):
        assert (out / name).read_text() == (tmp_path / "inproc" / name).read_text(), name


def test_a_killed_launcher_leaves_results_that_say_how_far_they_go(tmp_path):
    out = tmp_path / "run"
    launch = Launch("--robots", "2", "--ticks", "100000", "--checkpoint-every", "500",
                    "--out", str(out))
    try:
        assert wait_until(lambda: ticks_done(out) >= 500, 60)
        launch.children()
        launch.proc.kill()  # SIGKILL: no chance to clean up
        launch.proc.wait()
        # The children notice, the world stops and writes what it has.
        assert wait_until(lambda: not [p for p in launch.seen_children if alive(p)], 30)
    finally:
        launch.close()
    summary = load_summary(out)
    assert not summary["complete"] and 500 <= summary["ticks"] < 100000
    assert all(t < summary["ticks"] for t, _, _ in _events(out))
    assert (out / CHECKPOINT_FILE).exists()


def test_a_bad_checkpoint_is_named_and_the_world_exits_2(tmp_path):
    (tmp_path / CHECKPOINT_FILE).write_bytes(b"\x81\xa1v\x07 not a checkpoint")
    proc = start_module("antnav.world", "--listen", "tcp/127.0.0.1:0", "--out", str(tmp_path),
                        "--resume", stderr=-1, text=True)
    try:
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 2
    assert CHECKPOINT_FILE in err


def test_a_rerun_in_the_same_folder_starts_afresh(tmp_path):
    """The logs are appended to as a run goes: a new run in an old folder must not add its
    rows to the old ones, nor resume the old run's store or checkpoint. Without --overwrite
    the folder's run is kept and the new one refused."""
    out = tmp_path / "run"
    args = ("--robots", "2", "--ticks", "400", "--checkpoint-every", "200", "--out", str(out))
    code, err = Launch(*args).finish()
    assert code == 0, err
    first = (out / "events.csv").read_text(), (out / FIELD_FILE).read_text()
    assert first[0].count("\n") > 1
    code, err = Launch(*args).finish()
    assert code == 2 and "holds a run already (summary.json); give --overwrite" in err
    assert ((out / "events.csv").read_text(), (out / FIELD_FILE).read_text()) == first
    code, err = Launch(*args, "--overwrite").finish()
    assert code == 0, err
    assert ((out / "events.csv").read_text(), (out / FIELD_FILE).read_text()) == first
    assert "resumed_from_tick" not in load_summary(out)
    assert "resumed" not in (out / "logs" / "pheromone.log").read_text()


def test_a_second_process_with_a_taken_id_is_counted_and_stalls_nothing(tmp_path):
    out = tmp_path / "run"
    port = free_port()
    launch = Launch("--robots", "2", "--ticks", "2000", "--port", str(port), "--out", str(out))
    impostor = None
    try:
        assert wait_until(lambda: ticks_done(out) >= 0, 60)
        impostor = start_module("antnav.robot", "--connect", f"tcp/127.0.0.1:{port}", "--id", "1",
                                "--no-checkpoint")
        code, err = launch.finish()
    finally:
        kill_all([impostor])
        launch.close()
    assert code == 0, err
    summary = load_summary(out)
    assert summary["complete"] and summary["robots"] == 2
    assert summary["rejections"]["robot/act"] > 0  # its answers, or the other's, were refused
    world_log = (out / "logs" / "world.log").read_text()
    assert re.search(r"rejected on robot/act: .*robot 1\b", world_log), world_log


def test_a_run_whose_every_process_was_killed_loads_as_its_last_checkpoint(tmp_path):
    """SIGKILL of the world, the store, the robots and the launcher at once, mid-run: the
    folder holds the last checkpoint's summary, logs that went on past it and no final
    field; it loads as that checkpoint's partial run, its tables agreeing with its totals."""
    import warnings

    import antnav

    launch = Launch("--robots", "2", "--ticks", "1000000", "--scenario", "fig6b",
                    "--checkpoint-every", "300", "--out", str(tmp_path))
    try:
        assert wait_until(lambda: ticks_done(tmp_path) >= 600, 180)
        for pid in launch.children():
            os.kill(pid, signal.SIGKILL)
    finally:
        launch.close()
    assert not (tmp_path / FIELD_FILE).exists()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = antnav.Run.load(tmp_path)
    assert any("its last checkpoint, no final field" in str(w.message) for w in caught)
    assert run.field is None and run.summary["partial"] and not run.summary["complete"]
    ticks = run.summary["ticks"]
    assert ticks % 300 == 0 and ticks >= 600
    assert len(run.events) == 0 or run.events["tick"].max() < ticks
    with pytest.raises(ValueError, match="no final field"):
        run.plot()


def test_a_killed_robot_is_restarted_and_the_run_is_the_undisturbed_one(tmp_path):
    """SIGKILL of a robot mid-run: the launcher restarts it, it replays the ticks it played
    since its checkpoint and answers the tick the world waits for as the dead one would
    have; summary, events, trails and field equal an in-process run of the seed."""
    common = ("--robots", "3", "--scenario", "fig6b", "--ticks", "2000", "--seed", "300")
    out = tmp_path / "dist"
    launch = Launch(*common, "--checkpoint-every", "100", "--out", str(out))
    try:
        assert wait_until(lambda: ticks_done(out) >= 700, 60)
        pid = launch.pid_of("robot", 1)
        assert pid is not None
        _kill(pid)
        assert wait_until(lambda: (launch.pid_of("robot", 1) or pid) != pid, 20)
        code, err = launch.finish()
    finally:
        launch.close()
    assert code == 0, err
    assert "robot 1 died (signal 9); restarting it (restart 1 of 5)" in err
    robot_log = (out / "logs" / "robot-1.log").read_text()
    replayed = re.search(r"replayed (\d+) ticks from its journal; going on from tick (\d+)",
                         robot_log)
    assert replayed, robot_log
    assert int(replayed[2]) >= 700

    inproc = Launch(*common, "--inprocess", "--out", str(tmp_path / "inproc"))
    code, err = inproc.finish()
    assert code == 0, err
    a, b = load_summary(out), load_summary(tmp_path / "inproc")
    for s in (a, b):
        s.pop("rejections", None)  # counted by the world server only
    assert comparable(a) == comparable(b)
    for name in (FIELD_FILE, "events.csv", "trails.csv"):
        assert (out / name).read_text() == (tmp_path / "inproc" / name).read_text(), name
