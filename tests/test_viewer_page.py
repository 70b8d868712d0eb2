"""The viewer page in headless Chromium, against real runs: what it draws is what the world
holds. Chromium is Debian's (``.ci/run`` installs it); without it these tests skip, saying what
to install, except in CI (``CI`` set), where they fail (``browser.chromium_or_skip``)."""

from __future__ import annotations

import json
import signal
import time
import urllib.request

import pytest
from browser import MISSING, Browser, chromium_or_skip, find_chromium, in_ci
from swarm_helpers import Launch, kill_all, start_module, wait_until

from antnav.base.protocol import Keys, Scene, ScenePose, encode_control
from antnav.base.transport import free_port, open_session
from antnav.pheromone.store import decode_field
from antnav.viewer.recorder import Recorder
from antnav.world.scenario import load_scenario

KEYS = Keys()
# Without chromium the whole module skips, in one line. Not in CI: there the fixture fails each
# test instead (a failure here would be a collection error, which stops the whole run).
if find_chromium() is None and not in_ci():
    pytest.skip(MISSING, allow_module_level=True)


@pytest.fixture(scope="module")
def browser():
    chromium_or_skip()
    b = Browser()
    yield b
    b.close()


def page_up(url: str) -> bool:
    try:
        with urllib.request.urlopen(url, timeout=1.0) as resp:
            return resp.status == 200
    except OSError:
        return False


def ask(session, key: str) -> bytes:
    for reply in session.get(key, timeout=5.0):
        if reply.ok is not None:
            return reply.ok.payload.to_bytes()
    raise AssertionError(f"no reply on {key}")


def nonzero_cells(field: dict) -> list[list[int]]:
    kinds, conc = field["kinds"], field["conc"]
    rows, cols = kinds.shape
    return [[r, c, int(kinds[r, c]), int(conc[r, c])]
            for r in range(rows) for c in range(cols) if kinds[r, c]]


PIXEL_JS = """(() => {
  const v = window.antnavView, ctx = document.getElementById('arena').getContext('2d');
  const radius = v.info.config.body.radius;
  return window.antnavDrawn.robots.map((r) => {
    const h = r.heading * Math.PI / 180;  // a point inside the body, off the heading line
    const [x, y] = v.toCanvas(r.x - 0.5 * radius * Math.cos(h), r.y - 0.5 * radius * Math.sin(h));
    return Array.from(ctx.getImageData(Math.round(x), Math.round(y), 1, 1).data.slice(0, 3));
  });
})()"""
COLORS = ["#2e7d32", "#6a1b9a", "#00838f", "#ef6c00", "#5d4037"]


def test_page_draws_the_worlds_robots_and_field_and_pauses_the_run(browser, tmp_path):
    port, view_port = free_port(), free_port()
    endpoint, url = f"tcp/127.0.0.1:{port}", f"http://127.0.0.1:{view_port}/"
    launch = Launch("--robots", "3", "--ticks", "100000", "--seed", "2", "--port", str(port),
                    "--view", str(view_port), "--out", str(tmp_path / "run"))
    try:
        assert wait_until(lambda: page_up(url), timeout=30), "the viewer page never came up"
        browser.goto(url)
        browser.wait_drawn(lambda d: d["state"] == "running" and len(d["robots"]) == 3
                           and d["field"] is not None
                           and d["field"]["attractive"] + d["field"]["repulsive"] > 0,
                           timeout=60)
        # Pause from the page, as a person would, then compare with what the world says.
        browser.evaluate("document.getElementById('pause').click()")
        drawn = browser.wait_drawn(lambda d: d["state"] == "paused", timeout=10)
        with open_session("client", connect=[endpoint]) as session:
            scene = Scene.from_wire(ask(session, KEYS.world_scene))
            assert scene.paused
            field = decode_field(ask(session, KEYS.pheromone_field))
            cells = nonzero_cells(field)
            drawn = browser.wait_drawn(lambda d: d["tick"] == scene.tick
                                       and d["field"]["cells"] == cells, timeout=10)
            time.sleep(0.5)  # paused means paused: nothing moves on
            assert Scene.from_wire(ask(session, KEYS.world_scene)).tick == scene.tick
        assert drawn["arena"] == {"width": 1000.0, "height": 1000.0, "obstacles": 3,
                                  "targets": 6}
        assert [r["robot"] for r in drawn["robots"]] == [p.robot for p in scene.robots]
        for shown, pose in zip(drawn["robots"], scene.robots):
            assert shown["x"] == pytest.approx(pose.x, abs=1e-6)
            assert shown["y"] == pytest.approx(pose.y, abs=1e-6)
            assert shown["heading"] == pytest.approx(pose.heading, abs=1e-6)
            assert shown["target"] == pose.target
        assert drawn["field"]["attractive"] == int((field["kinds"] == 1).sum())
        assert drawn["field"]["repulsive"] == int((field["kinds"] == 2).sum())
        assert drawn["totals"]["captures"] == scene.totals["captures"]
        # The pixels: each robot's body is painted in its colour where the world puts it.
        # (A robot near another may lie under its label: those are left out.)
        checked = 0
        for shown, rgb in zip(drawn["robots"], browser.evaluate(PIXEL_JS)):
            if any(o is not shown and abs(o["x"] - shown["x"]) + abs(o["y"] - shown["y"]) < 300
                   for o in drawn["robots"]):
                continue
            want = COLORS[shown["robot"]]
            assert rgb == [int(want[i:i + 2], 16) for i in (1, 3, 5)], (shown, rgb)
            checked += 1
        assert checked or len(drawn["robots"]) > 1
        shot = browser.screenshot(tmp_path / "viewer.png")
        assert shot.stat().st_size > 20_000

        browser.evaluate("document.getElementById('pause').click()")  # resume
        browser.wait_drawn(lambda d: d["state"] == "running" and d["tick"] > scene.tick,
                           timeout=10)
        with open_session("client", connect=[endpoint]) as session:
            session.put(KEYS.world_control, encode_control("stop"))
        code, _, err = launch.wait(timeout=30)
        assert code == 130, err  # stopped early, results written
        assert "viewer: http://127.0.0.1:" in err
        # The launcher's viewer leaves with the run; the page says so and keeps the last state.
        drawn = browser.wait_drawn(lambda d: d["socket"] == "closed", timeout=10)
        assert drawn["state"] == "finished" and len(drawn["robots"]) == 3
        summary = json.loads((tmp_path / "run" / "summary.json").read_text())
        assert drawn["tick"] == summary["ticks"]
    finally:
        launch.close()


def test_page_says_when_the_world_is_unreachable_and_shows_robots_come_and_go(browser,
                                                                             tmp_path):
    port, view_port = free_port(), free_port()
    endpoint, url = f"tcp/127.0.0.1:{port}", f"http://127.0.0.1:{view_port}/"
    viewer = start_module("antnav.viewer", "--connect", endpoint, "--port", str(view_port))
    world = robot = None
    try:
        assert wait_until(lambda: page_up(url), timeout=30)
        browser.goto(url)
        browser.wait_drawn(lambda d: d["state"] == "unreachable", timeout=10)
        assert browser.evaluate("document.getElementById('banner').hidden") is False
        assert "not reachable" in browser.evaluate("document.getElementById('banner').textContent")

        world = start_module("antnav.world", "--listen", endpoint, "--robots", "0", "--ticks",
                             "100000", "--pheromone", "off", "--scenario", "fig6b",
                             "--log-level", "WARNING")
        drawn = browser.wait_drawn(lambda d: d["reachable"] and d["arena"] is not None,
                                   timeout=30)
        assert drawn["arena"]["targets"] == 4 and drawn["robots"] == []
        assert browser.evaluate("document.getElementById('banner').hidden") is True

        robot = start_module("antnav.robot", "--connect", endpoint, "--id", "4")
        browser.wait_drawn(lambda d: d["state"] == "running"
                           and [r["robot"] for r in d["robots"]] == [4], timeout=30)
        robot.send_signal(signal.SIGINT)  # taken out by its operator: it leaves the run
        robot.wait()
        browser.wait_drawn(lambda d: d["robots"] == [], timeout=10)
        log = browser.evaluate("document.getElementById('log').textContent")
        assert "robot 4 attached" in log and "robot 4 left" in log

        world.kill()
        world.wait()
        browser.wait_drawn(lambda d: d["state"] == "unreachable", timeout=10)
        browser.screenshot(tmp_path / "unreachable.png")
    finally:
        kill_all([robot, world, viewer])


def test_replay_plays_in_the_page_with_pause_speed_and_restart(browser, tmp_path):
    path = tmp_path / "made.mcap"
    rec = Recorder(path)
    info = {"v": 1, "scenario": load_scenario("fig6b").to_dict(),
            "config": {"body": {"radius": 35.0}, "capture_radius": 50.0}}
    rec.record(KEYS.world_info, info, at_ns=0)
    for i in range(101):  # ten seconds of recording, a scene every 0.1 s
        pose = ScenePose(robot=0, x=100.0 + 4 * i, y=300.0, heading=0.0, speed=4.0, target=0)
        scene = Scene(tick=10 * i, ticks=1000, state="running", paused=False, robots=[pose],
                      per_robot=[{"robot": 0, "captures": i // 10}], totals={"captures": i // 10})
        rec.record(KEYS.world_scene, scene.to_wire(), at_ns=i * 100_000_000)
    rec.close()
    port = free_port()
    url = f"http://127.0.0.1:{port}/"
    viewer = start_module("antnav.viewer", "--replay", str(path), "--speed", "0.5",
                          "--port", str(port))
    try:
        assert wait_until(lambda: page_up(url), timeout=30)
        browser.goto(url)
        browser.wait_drawn(lambda d: d["mode"] == "replay" and d["tick"] > 0, timeout=10)
        assert browser.evaluate("document.getElementById('speed').value") == "0.5"
        browser.evaluate("document.getElementById('pause').click()")
        paused = browser.wait_drawn(lambda d: d["replay"]["paused"], timeout=5)
        time.sleep(0.5)
        assert browser.drawn()["tick"] == paused["tick"] < 1000
        browser.evaluate("const s = document.getElementById('speed'); s.value = '50';"
                         "s.dispatchEvent(new Event('change'))")
        browser.evaluate("document.getElementById('pause').click()")
        done = browser.wait_drawn(lambda d: d["replay"]["done"], timeout=10)
        assert done["tick"] == 1000 and done["replay"]["speed"] == 50
        assert done["robots"] == [{"robot": 0, "x": 500.0, "y": 300.0, "heading": 0.0,
                                   "target": 0}]
        # Paused, then Restart: back at the recording's first instant, and it stays there.
        browser.evaluate("document.getElementById('pause').click()")
        browser.wait_drawn(lambda d: d["replay"]["paused"], timeout=5)
        assert browser.evaluate("document.getElementById('restart').hidden") is False
        browser.evaluate("document.getElementById('restart').click()")
        again = browser.wait_drawn(lambda d: d["replay"]["position_s"] == 0, timeout=10)
        assert again["tick"] == 0 and not again["replay"]["done"]
    finally:
        kill_all([viewer])
