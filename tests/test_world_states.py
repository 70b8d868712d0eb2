"""The world server through its states: waiting, paused before the first tick, running,
paused, resumed, restarted from a checkpoint and finished, with peers sending anything at
any time (issue 18: a peer could crash the world)."""

from __future__ import annotations

import json
import queue
import time

import zenoh

from antnav.protocol import Act, ActRefused, Keys, Scene, Sense, encode, encode_control
from antnav.transport import free_port, zenoh_config
from tests.swarm_helpers import kill_all, start_module, wait_until

KEYS = Keys()


def test_an_act_while_paused_before_the_first_tick_is_refused_and_the_run_goes_on(tmp_path):
    """As a new user found it: a "pause" (from the viewer) before tick 0, then an Act for
    tick 0 from robot 0. The world died of it (AttributeError: no ``_acts`` yet); it must
    refuse the Act (no Sense of tick 0 was sent), tell the robot why, and play the run once
    it is resumed."""
    port = free_port()
    out = tmp_path / "run"
    world = start_module("world", "--listen", f"tcp/127.0.0.1:{port}", "--robots", "1",
                         "--ticks", "5", "--pheromone", "off", "--out", str(out),
                         "--scenario", "fig6b", stderr=-1, text=True)
    conf = zenoh_config("client", connect=[f"tcp/127.0.0.1:{port}"])
    got: queue.SimpleQueue = queue.SimpleQueue()
    try:
        with zenoh.open(conf) as s:
            world_up = s.liveliness().declare_subscriber(KEYS.world_alive, history=True)
            assert wait_until(lambda: world_up.try_recv() is not None, 60), "no world"
            subs = [s.declare_subscriber(KEYS.world_scene, lambda smp: got.put(
                        ("scene", Scene.from_wire(smp.payload.to_bytes())))),
                    s.declare_subscriber(KEYS.sense(0), lambda smp: got.put(
                        ("sense", Sense.from_wire(smp.payload.to_bytes())))),
                    s.declare_subscriber(KEYS.error(0), lambda smp: got.put(
                        ("error", ActRefused.from_wire(smp.payload.to_bytes()))))]
            s.put(KEYS.world_control, encode_control("pause"))

            def paused() -> bool:  # the world has taken the pause (asked, not assumed)
                return any(r.ok is not None and Scene.from_wire(r.ok.payload.to_bytes()).paused
                           for r in s.get(KEYS.world_scene, timeout=2.0))

            assert wait_until(paused, 30), "the world did not take the pause"
            token = s.liveliness().declare_token(KEYS.robot_alive(0))

            def next_of(kind: str, timeout: float = 30.0):
                deadline = time.monotonic() + timeout
                while time.monotonic() < deadline:
                    assert world.poll() is None, f"the world died: {world.communicate()[1]}"
                    try:
                        what, message = got.get(timeout=0.2)
                    except queue.Empty:
                        continue
                    if what == kind:
                        return message
                raise AssertionError(f"no {kind} within {timeout} s")

            scene = next_of("scene")
            while not scene.paused:
                scene = next_of("scene")
            assert scene.tick == 0 and [p.robot for p in scene.robots] == [0]
            s.put(KEYS.act(0), encode(Act(tick=0, robot=0, turn=0.0, speed_step=0)))
            refused = next_of("error")
            assert refused.reason == "wrong_tick" and refused.tick == 0, refused
            assert world.poll() is None, world.communicate()[1]
            s.put(KEYS.world_control, encode_control("resume"))
            for tick in range(5):
                sense = next_of("sense")
                assert sense.tick == tick
                s.put(KEYS.act(0), encode(Act(tick=tick, robot=0, turn=1.0, speed_step=0)))
            code = world.wait(timeout=30)
            token.undeclare()
            for sub in subs:
                sub.undeclare()
        err = world.stderr.read()
        assert code == 0, err
        summary = json.loads((out / "summary.json").read_text())
        assert summary["complete"] and summary["ticks"] == 5
        assert summary["act_refusals"]["wrong_tick"] == 1, summary["act_refusals"]
    finally:
        kill_all([world])
