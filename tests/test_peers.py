"""One bad, slow or noisy peer cannot stall, split or reshape a run (antnav.reliability;
tools/chaos.py --peer): each test is one short lockstep run with one misbehaving peer in it,
against the clean in-process run of the same seed."""

from __future__ import annotations

import time

from swarm_helpers import wait_until

from antnav.base.transport import free_port
from antnav.reliability.peer_runs import peer_run


def _ok(report: dict) -> dict:
    assert report["exit"] == 0, report["launcher_err"]
    summary = report["summary"]
    assert summary["complete"], summary
    return summary


def test_a_flood_on_every_key_changes_nothing_and_the_run_keeps_going(tmp_path):
    """Garbage of up to 200 KB on every key, and garbage queries to everything, for 3 s at
    50 MB/s (tools/chaos.py --peer flood does 10 s, as fast as it goes)."""
    report = peer_run("flood", tmp_path, robots=3, ticks=2500, seconds=3.0, rate_mb_s=50)
    _ok(report)
    flood = report["flood"]
    assert flood["mb_per_s"] > 20, flood  # a real flood, from one client
    assert flood["ticks_during"][1] > flood["ticks_during"][0], flood  # no stall
    assert report["departures"] == []  # nobody's presence went
    assert report["same_results"]  # summary, events and field: the clean run's
    assert report["summary"]["act_refusals"]["malformed"] > 0  # it did reach the world


def _difference(report: dict) -> str:
    """What differs between the disturbed run and its in-process twin, for a failure."""
    from antnav.world.results import comparable

    a, b = comparable(report["summary"]), comparable(report["clean"])
    keys = sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))
    return f"summary keys differing: {keys}; totals {a.get('totals')} vs {b.get('totals')}"


def test_a_robot_frozen_for_3_s_is_not_declared_gone(tmp_path):
    report = peer_run("freeze", tmp_path, robots=3, ticks=1500, seconds=3.0)
    _ok(report)
    assert report["departures"] == []
    assert report["same_results"], _difference(report)


def test_a_refused_act_is_answered_and_a_tick_deadline_ends_a_silent_robot(tmp_path):
    """Robot 3 sends a malformed Act twice: the first time it corrects itself on the world's
    answer; the second time it stays silent, and --tick-deadline 1 lets the run go on."""
    report = peer_run("bad-act", tmp_path, robots=3, ticks=1500,
                      extra=("--tick-deadline", "1"))
    summary = _ok(report)
    assert [reason for reason, _ in report["refusals"]] == ["malformed", "malformed"]
    assert all("speed_step" in detail for _, detail in report["refusals"])
    assert summary["act_refusals"]["malformed"] == 2
    assert summary["tick_deadline"] == {"seconds": 1.0, "missed": 1, "fired": True}
    per_robot = {r["robot"]: r for r in summary["per_robot"]}
    assert per_robot[3]["missed_ticks"] == 1
    assert all(per_robot[r]["missed_ticks"] == 0 for r in (0, 1, 2))


def test_reads_out_of_order_are_refused_and_change_nothing(tmp_path):
    report = peer_run("reads", tmp_path, robots=3, ticks=1000)
    _ok(report)
    answers = report["answers"]
    for name in ("ahead", "far ahead", "far ahead, shared key", "deposit ahead"):
        assert answers[name][0] == "error" and answers[name][2] == "ahead", (name, answers)
    assert answers["behind"][0] == "error" and answers["behind"][2] == "behind"
    assert answers["another robot's name"][:2] == \
        ("error", "read for robot 10 asked on robot 9's key")
    assert report["same_results"]  # nobody's held-back deposits were pulled forward


# -- the world's side, without zenoh -------------------------------------------------------


def test_every_refused_act_is_counted_by_reason_and_told_to_the_robot_of_its_key():
    import msgpack

    from antnav.base.protocol import Act, ActRefused, Keys, encode, pack
    from antnav.world.wire import ActArrived
    from tests.world_harness import memory_server

    server, keys = memory_server(3), Keys()  # tick 0 in play
    link = server.link

    def send(rid: int, payload: bytes) -> None:
        link.arrive(ActArrived(keys.act(rid), payload))
        server.step()

    def act(tick: int, rid: int, turn: float) -> Act:
        return Act(tick=tick, robot=rid, turn=turn, speed_step=1, retrace=0, events=[])

    good = act(0, 1, 1.0)
    bad = dict(good.to_wire(), speed_step=1.5)
    send(1, pack(bad))                                                    # malformed
    send(2, encode(good))                                                 # wrong_key
    send(7, encode(act(0, 7, 0.0)))                                       # unknown_robot
    send(1, encode(act(3, 1, 0.0)))                                       # wrong_tick
    send(1, encode(good))                                                 # accepted
    send(1, encode(good))                      # the same again: a resend, not counted
    send(1, encode(act(0, 1, 2.0)))                                       # duplicate
    assert server.intake.acts == {1: good}
    assert server.intake.refusals == {"malformed": 1, "wrong_key": 1, "unknown_robot": 1,
                                      "wrong_tick": 1, "duplicate": 1}
    told = [(keys.error(rid), ActRefused.from_wire(p)) for rid, p in link.errors]
    assert [(key, r.reason) for key, r in told] == [
        (keys.error(1), "malformed"), (keys.error(2), "wrong_key"),
        (keys.error(7), "unknown_robot"), (keys.error(1), "wrong_tick"),
        (keys.error(1), "duplicate")]
    assert "speed_step" in told[0][1].detail
    # Garbage is told at most 3 times a tick per robot: the world is no amplifier.
    for _ in range(10):
        send(0, msgpack.packb({"v": 1}))
    assert sum(rid == 0 for rid, _ in link.errors) == 3
    summary = server.summary(1.0, complete=False)
    assert summary["act_refusals"]["malformed"] == 11 and "tick_deadline" not in summary


def test_a_listener_on_every_key_neither_slows_nor_stalls_the_run(tmp_path, monkeypatch):
    """A plain client subscribed to antnav/** (zenoh's defaults, as a stranger's would be)
    costs the lockstep run neither its pace (it took a 3-robot run from ~500 to 0 ticks/s)
    nor, SIGSTOPped with a 1 s lease, a stall when the hub drops it, nor anyone's presence
    (docs/RELIABILITY.md, "A listener"). Loose bounds for a shared two-core machine: half
    the pace, a 2.5 s gap."""
    from antnav.reliability.listeners import (
        FROZEN_LEASE_ENV,
        TickWatch,
        attach,
        detach,
        launch_run,
        stop_run,
    )

    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    launch = launch_run(port, tmp_path / "run", robots=3, scenario="fig6b", seed=1, extra=[])
    watch = TickWatch(endpoint)
    try:
        assert wait_until(lambda: watch.tick >= 200, 60), "the run did not start"

        def pace(kind: str | None, seconds: float) -> dict:
            proc = attach(endpoint, kind, "antnav/**") if kind else None
            start = time.monotonic()
            time.sleep(seconds)
            measured = watch.window(start, time.monotonic())
            if proc is not None:
                detach(proc)
            return measured

        alone = [pace(None, 2.5)]
        live = pace("live", 2.5)
        alone.append(pace(None, 2.5))
        monkeypatch.setenv(FROZEN_LEASE_ENV, "1000")  # the hub drops its link ~1 s in
        frozen = pace("frozen", 4.0)
        after = pace(None, 1.5)
    finally:
        watch.close()
        err = stop_run(launch)
    reference = max(a["ticks_per_s"] for a in alone)
    assert reference > 50, (alone, err)
    assert live["ticks_per_s"] > reference / 2, (live, alone)
    assert frozen["longest_gap_s"] < 2.5, (frozen, alone)
    assert after["ticks_per_s"] > 0, after
    world_log = (tmp_path / "run" / "logs" / "world.log").read_text()
    assert "presence went" not in world_log and "went away" not in world_log, world_log[-3000:]


def test_a_robot_still_silent_is_sent_its_sense_again():
    """The hub drops what a full link cannot take (listener_qos): a Sense lost that way is
    sent again to the robots still silent, not to those that answered or have gone, and
    the count is a transport figure (not compared between runs)."""
    from antnav.base.protocol import Act, Keys, encode
    from antnav.world.clock import SENSE_REPEAT_S
    from antnav.world.results import comparable
    from antnav.world.wire import ActArrived, RobotToken
    from tests.world_harness import FakeTime, memory_server

    keys, now = Keys(), FakeTime()
    server = memory_server(3, now=now)  # tick 0 in play
    link = server.link
    first = dict(link.senses)
    link.senses.clear()
    answer = Act(tick=0, robot=1, turn=0.0, speed_step=1, retrace=0, events=[])
    link.arrive(ActArrived(keys.act(1), encode(answer)),
                RobotToken(keys.robot_alive(2), False))  # gone: its Sense waits for it
    server.step()
    server.step()
    assert link.senses == []
    now.advance(SENSE_REPEAT_S + 0.1)
    server.step()
    assert link.senses == [(0, first[0])]
    link.arrive(RobotToken(keys.robot_alive(2), True))  # back within its grace: sent again
    server.step()
    assert link.senses == [(0, first[0]), (2, first[2])]
    summary = server.summary(1.0, complete=False)
    assert summary["senses_resent"] == 1 and "senses_resent" not in comparable(summary)
