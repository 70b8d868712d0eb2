"""The fig6a probe (antnav.experiments.probes.table3): its recording reproduces the
in-process run, and its pure parts."""

import math

import numpy as np
import pytest

from antnav import Swarm
from antnav.base.settings import load_profile
from antnav.experiments.probes import arena, behaviour, routes, table3, trace
from antnav.world.scenario import load_scenario


def test_the_recorded_run_is_the_inprocess_run_and_its_trace_gives_the_steering_share():
    profile = load_profile("default")
    scenario = load_scenario("fig6a")
    ticks, seed = 400, 3
    plain = Swarm(scenario, 5, seed, False, profile, ticks=ticks)
    plain.run()
    run, recorded = trace.probe_run(scenario, 5, ticks, seed, profile)
    assert run.world.event_log == plain.world.event_log
    assert run.world.totals() == plain.world.totals()
    assert [(b.robot, b.tick) for b in run.rule_bases] == \
        [(b.robot, b.tick) for b in plain.rule_bases]
    assert all((a.ro == b.ro).all() and (a.rd == b.rd).all()
               for a, b in zip(run.rule_bases, plain.rule_bases))
    # The trace holds what the world's steering diagnostic saw, tick by tick.
    targets = np.array([[t.x, t.y] for t in scenario.targets])
    cur = recorded.target.astype(int)
    off = arena.bearing_off(recorded.xy[..., 0], recorded.xy[..., 1], recorded.heading,
                            targets[cur, 0], targets[cur, 1])
    flags = arena.seeking(off, recorded.turn)
    counted = flags[flags >= 0]
    world = run.world.totals()
    assert counted.mean() == pytest.approx(world["steering_share"], abs=1e-12)
    assert len(recorded.events) == len(run.world.event_log)


def test_seeds_refuse_the_reserved_range_and_overrides_read_toml(capsys):
    for bad in ("99-100", "3-1", "x", ""):
        with pytest.raises(SystemExit) as refused:
            table3.main(["--seeds", bad, "--out", "unused"])
        assert refused.value.code == 2
        assert capsys.readouterr().err.startswith(f"error: --seeds {bad!r}: ")
    assert table3.overrides_dict(["body.light_blocked=true", "body.light_half_distance=200",
                                 "brain.replacement=parents"]) == \
        {"body": {"light_blocked": True, "light_half_distance": 200},
         "brain": {"replacement": "parents"}}
    with pytest.raises(ValueError):
        table3.parse_override("light_blocked=true")


def test_regions_take_the_first_that_applies():
    rects = np.array([[475.0, 250.0, 525.0, 350.0]])
    targets = np.array([[360.0, 300.0], [640.0, 300.0]])
    x = np.array([440.0, 500.0, 500.0, 50.0, 250.0])
    y = np.array([300.0, 420.0, 560.0, 300.0, 450.0])
    codes = arena.region_codes(arena.Arena(1000.0, 600.0, rects, targets, 35.0, 50.0), x, y)
    # Within 100 of T1 and of the obstacle: a target wins; then the obstacle (70 above it),
    # a wall (40 below the top) and one in the open.
    assert [arena.REGIONS[c] for c in codes] == ["target", "obstacle", "wall", "wall", "open"]


def test_seeking_is_the_world_convention_and_spinning_the_circling_test():
    # Target to the left (off > 0): a left turn is negative; within 15 degrees not counted.
    assert arena.seeking(np.array([40.0, 40.0, -40.0, 10.0]),
                         np.array([-5.0, 5.0, 5.0, 5.0])).tolist() == [1, 0, 1, -1]
    # As the brain's test: a full window of 50 turns summing to 360 degrees or more.
    steady = np.full((60, 1), 15.0)
    spin = arena.spinning(steady)
    assert not spin[:49].any() and spin[49:].all()
    burst = np.zeros((80, 1))
    burst[10:34] = 15.0  # 24 turns of 15: 360 within every window holding them all
    assert arena.spinning(burst)[:, 0].tolist() == [False] * 49 + [True] * (60 - 49) \
        + [False] * 20
    assert not arena.spinning(np.tile([[15.0], [-15.0]], (40, 1))).any()


def test_shortest_routes_around_the_obstacle():
    # fig6a: tangents to the rounded corner (35 around (475, 350)), its arc, the 50 along the
    # top and back down: 2 (sqrt(125.4^2 - 35^2) + 35 * 0.693) + 50 = 339.3.
    exact = 2 * (math.sqrt(115**2 + 50**2 - 35**2)
                 + 35 * (math.atan2(50, 115) + math.asin(35 / math.hypot(115, 50)))) + 50
    legs = routes.optimum_legs([(360, 300), (640, 300)], [(475, 250, 525, 350)], 35, 50)
    assert legs["target_to_target_mean"] == pytest.approx(exact, abs=0.5)
    assert legs["capture_to_capture_mean"] == pytest.approx(exact - 100, abs=0.5)
    square = routes.optimum_legs([(200, 200), (400, 200), (400, 400), (200, 400)], [], 35, 50)
    assert square["target_to_target_mean"] == 200.0
    # Heading for each centre from where the last capture circle was entered.
    assert 140 < square["capture_to_capture_mean"] < 150


def test_leg_fates_name_what_broke_each_trail():
    ticks = 100
    xy = np.zeros((ticks, 1, 2))
    xy[:, 0] = (300.0, 300.0)
    xy[41, 0] = (440.0, 300.0)  # beside the obstacle at tick 40's event
    xy[61, 0] = (37.0, 300.0)  # at the left wall
    col, cap, mono = (trace.EVENT_KINDS.index(k) for k in ("collision", "capture", "monotony"))
    events = np.array([[10, 0, cap], [20, 0, cap], [40, 0, col], [50, 0, cap], [60, 0, col],
                       [70, 0, cap], [80, 0, mono], [90, 0, cap]])
    recorded = trace.Trace(xy, np.zeros((ticks, 1)), np.zeros((ticks, 1), np.int8),
                           np.zeros((ticks, 1, 14), np.int16), np.zeros((ticks, 1), np.int8),
                           np.zeros((ticks, 1), np.int8), events, np.zeros((0, 3)))
    room = arena.Arena(1000.0, 600.0, np.array([[475.0, 250.0, 525.0, 350.0]]),
                       np.array([[360.0, 300.0], [640.0, 300.0]]), 35.0, 50.0)
    fates = behaviour.leg_fates(room, recorded)
    assert {k: v["legs"] for k, v in fates.items()} == {
        "intact": 1, "collision at a wall": 1, "collision at the obstacle": 1, "monotony": 1}
    assert fates["collision at the obstacle"]["median_ticks"] == 20
