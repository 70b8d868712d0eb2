"""The world's physics and event rules, driven directly (no Zenoh)."""

import math

import pytest

from antnav.base.protocol import CAPTURE, COLLISION, CONTACT, MONOTONY, Act
from antnav.base.settings.world_config import BodyConfig, WorldConfig
from antnav.world.scenario import Pose, Rect, Scenario, Target
from antnav.world.sim import World, summarise_stats


def arena(obstacles=(), targets=((900.0, 900.0), (100.0, 900.0)), starts=None):
    return Scenario(name="test", width=1000.0, height=1000.0,
                    obstacles=tuple(Rect(*o) for o in obstacles),
                    targets=tuple(Target(*t) for t in targets),
                    starts=tuple(starts or (Pose(500.0, 500.0, 0.0),)), robots=1, ticks=100)


def act(world, rid=0, turn=0.0, speed_step=1, retrace=0, events=()):
    return Act(tick=world.tick, robot=rid, turn=turn, speed_step=speed_step, retrace=retrace,
               events=list(events))


def run(world, ticks, **kw):
    for _ in range(ticks):
        world.senses()
        world.step({rid: act(world, rid, **kw) for rid in world.robots})


def test_turn_is_clockwise_and_speed_steps_within_bounds():
    world = World(arena())
    r = world.add_robot(0, Pose(500.0, 500.0, 90.0))
    world.step({0: act(world, turn=15.0, speed_step=1)})
    assert r.heading == pytest.approx(75.0)
    assert r.speed == pytest.approx(2.5)
    x, y = r.body.position
    assert (x, y) == pytest.approx((500 + 2.5 * math.cos(math.radians(75)),
                                    500 + 2.5 * math.sin(math.radians(75))))
    run(world, 20, speed_step=1)
    assert r.speed == 4.0
    run(world, 20, speed_step=-1)
    assert r.speed == 0.5


def test_out_of_range_commands_are_clamped_and_counted():
    world = World(arena())
    r = world.add_robot(0, Pose(500.0, 500.0, 0.0))
    world.step({0: act(world, turn=90.0, speed_step=5, retrace=50)})
    assert r.heading == pytest.approx(345.0)
    assert r.stats.clamped_commands == 1
    world.step({0: act(world, turn=-3.0)})
    assert r.stats.clamped_commands == 1


def test_driving_into_a_wall_is_one_collision_event_reported_next_tick():
    world = World(arena())
    r = world.add_robot(0, Pose(900.0, 500.0, 0.0))  # 100 - 35 = 65 from the east wall
    events = []
    for _ in range(60):
        senses = world.senses()
        events += [e.kind for e in senses[0].events]
        world.step({0: act(world, speed_step=1)})
    assert events.count(COLLISION) == 1
    assert r.stats.collisions == 1
    # The body never goes through the wall.
    assert r.body.position.x <= 1000.0 - 35.0 + 0.5
    collision_log = [e for e in world.event_log if e[2] == COLLISION]
    assert len(collision_log) == 1


def test_collision_event_carries_the_front_readings():
    world = World(arena(obstacles=[(600.0, 400.0, 700.0, 600.0)]))
    world.add_robot(0, Pose(550.0, 500.0, 0.0))  # rim 15 from the obstacle
    world.step({0: act(world, speed_step=1)})
    for _ in range(10):
        sense = world.senses()[0]
        if sense.events:
            break
        world.step({0: act(world, speed_step=1)})
    event = sense.events[0]
    assert event.kind == COLLISION
    assert event.ir[2] > 900 and event.ir[3] > 900   # the front pair sees the obstacle
    assert event.ir[6] == 0 and event.ir[7] == 0


def test_retrace_undoes_the_last_movements_backwards():
    world = World(arena())
    r = world.add_robot(0, Pose(500.0, 500.0, 0.0))
    trail = []
    for _ in range(5):
        trail.append(tuple(r.body.position))
        world.step({0: act(world, speed_step=0)})
    odometer = r.stats.distance
    assert odometer == pytest.approx(10.0)
    world.step({0: act(world, speed_step=0, retrace=3)})
    assert tuple(r.body.position) == pytest.approx(trail[2])  # three moves undone, no new one
    assert r.stats.distance == pytest.approx(16.0)           # the path driven back counts
    world.step({0: act(world, speed_step=0, retrace=10)})    # only two moves left to undo
    assert tuple(r.body.position) == pytest.approx(trail[0])


def test_capture_advances_the_sequence_and_wraps():
    targets = ((560.0, 500.0), (440.0, 500.0))
    world = World(arena(targets=targets))
    r = world.add_robot(0, Pose(500.0, 500.0, 0.0))
    captured = []
    heading_flip = {0: 0.0}
    for _ in range(400):
        sense = world.senses()[0]
        captured += [e.target for e in sense.events if e.kind == CAPTURE]
        # Drive towards the current target by turning on the spot.
        tx, ty = targets[sense.target]
        want = math.degrees(math.atan2(ty - sense.y, tx - sense.x))
        turn = max(-15.0, min(15.0, (sense.heading - want + 180) % 360 - 180))
        world.step({0: act(world, turn=turn, speed_step=0)})
        heading_flip[0] = turn
    assert captured[:4] == [0, 1, 0, 1]
    assert r.stats.captures == len(captured)
    # Every capture after the first closes an intact trail: nothing broke them.
    assert r.stats.intact_trails == r.stats.captures - 1
    assert r.stats.mean_distance > 0


def test_capture_event_light_is_that_of_the_captured_target():
    targets = ((540.0, 500.0), (100.0, 100.0))
    world = World(arena(targets=targets))
    world.add_robot(0, Pose(450.0, 500.0, 0.0))
    for _ in range(40):
        world.step({0: act(world, speed_step=0)})
        if world.robots[0].events:
            break
    event = world.robots[0].events[0]
    assert event.kind == CAPTURE and event.target == 0
    assert max(event.light[2], event.light[3]) > 300       # target 0, straight ahead
    assert world.senses()[0].light[2] < event.light[2]    # now the far target 1 shines


def test_monotony_and_collision_break_intact_trails():
    targets = ((560.0, 500.0), (440.0, 500.0))
    world = World(arena(targets=targets))
    r = world.add_robot(0, Pose(500.0, 500.0, 0.0))
    for _ in range(60):
        world.step({0: act(world, speed_step=0)})
        if r.stats.captures:
            break
    assert r.stats.captures == 1
    world.step({0: act(world, turn=15, speed_step=0, events=[MONOTONY])})
    assert r.stats.monotony == 1 and r.trail_start is None
    assert (world.tick - 1, 0, MONOTONY) in world.event_log


def test_robot_contact_is_reported_to_both_and_is_not_a_collision():
    world = World(arena(starts=[Pose(300.0, 500.0, 0.0), Pose(400.0, 500.0, 180.0)]))
    world.add_robot(0, Pose(300.0, 500.0, 0.0))
    world.add_robot(1, Pose(400.0, 500.0, 180.0))
    kinds = {0: [], 1: []}
    for _ in range(30):
        for rid, sense in world.senses().items():
            kinds[rid] += [e.kind for e in sense.events]
        world.step({rid: act(world, rid, speed_step=0) for rid in (0, 1)})
    assert kinds[0].count(CONTACT) == 1 and kinds[1].count(CONTACT) == 1
    assert COLLISION not in kinds[0] + kinds[1]
    stats = world.all_stats()
    assert stats[0].robot_contacts == 1 and stats[0].collisions == 0
    # The bodies push on each other but never overlap.
    gap = world.robots[1].body.position.x - world.robots[0].body.position.x
    assert gap >= 70.0 - 1.0


def test_departed_robots_keep_their_statistics():
    world = World(arena(starts=[Pose(300.0, 500.0, 0.0), Pose(600.0, 500.0, 0.0)]))
    world.add_robot(0)
    world.add_robot(1)
    run(world, 10)
    world.remove_robot(1)
    run(world, 10)
    stats = world.all_stats()
    assert stats[1].ticks == 10 and stats[0].ticks == 20
    summary = summarise_stats(stats)
    assert [r["robot"] for r in summary["per_robot"]] == [0, 1]


def test_same_commands_give_the_same_world():
    def positions():
        world = World(arena(obstacles=[(600.0, 300.0, 650.0, 700.0)],
                            starts=[Pose(500.0, 500.0, 0.0), Pose(500.0, 600.0, 0.0)]),
                      WorldConfig())
        world.add_robot(0)
        world.add_robot(1)
        for t in range(300):
            world.senses()
            world.step({rid: act(world, rid, turn=((t * 7 + rid * 3) % 31) - 15.0,
                                 speed_step=1 if t % 3 else -1, retrace=5 if t % 50 == 49 else 0)
                        for rid in (0, 1)})
        return [tuple(r.body.position) for r in world.robots.values()], world.event_log

    assert positions() == positions()


def test_add_robot_uses_the_scenario_start_pose_for_its_id():
    starts = [Pose(200.0, 200.0, 0.0), Pose(800.0, 200.0, 90.0)]
    world = World(arena(starts=starts))
    r = world.add_robot(1)
    assert tuple(r.body.position) == (800.0, 200.0) and r.heading == 90.0


def test_on_moved_gets_the_new_positions_in_robot_order():
    world = World(arena())
    for rid in (2, 0, 1):
        world.add_robot(rid)
    seen = []

    def on_moved(robots, xs, ys):
        # Called once the bodies have moved, still within the step.
        seen.append((list(robots), list(xs), list(ys), world.tick))

    before = {s["robot"]: (s["x"], s["y"]) for s in world.snapshot()}
    world.step({rid: act(world, rid) for rid in (0, 1, 2)}, on_moved=on_moved)
    after = world.snapshot()
    assert len(seen) == 1
    robots, xs, ys, tick = seen[0]
    assert robots == [0, 1, 2] and tick == 0
    assert [(s["x"], s["y"]) for s in after] == list(zip(xs, ys))
    assert all((x, y) != before[rid] for rid, x, y in zip(robots, xs, ys))
    senses = world.senses()
    assert [(senses[r].x, senses[r].y) for r in robots] == list(zip(xs, ys))


# -- a reading of 3.2: retrace_mode "ticks" -----------------------------------------------

def _drive_a_wiggly_path(world, r, moves=12):
    """Moves with turns and speed changes; the pose (x, y, heading, speed) before each."""
    poses = []
    for k in range(moves):
        poses.append((*r.body.position, r.heading, r.speed))
        world.step({0: act(world, turn=(-7.0, 4.0, 11.0)[k % 3], speed_step=(1, -1, 0)[k % 3])})
    return poses


def test_ticks_retrace_goes_back_one_movement_a_tick_undoing_turns_and_ignoring_acts():
    world = World(arena(), WorldConfig(retrace_mode="ticks"))
    r = world.add_robot(0, Pose(400.0, 500.0, 30.0))
    poses = _drive_a_wiggly_path(world, r)
    odometer = r.stats.distance
    points = [p[:2] for p in poses] + [tuple(r.body.position)]
    driven = [math.hypot(a[0] - b[0], a[1] - b[1]) for a, b in zip(points, points[1:])]
    # The act asking for the retrace, then acts that would turn hard and speed up: ignored.
    world.step({0: act(world, turn=15.0, speed_step=1, retrace=10)})
    for k in range(1, 11):
        x, y, heading, speed = poses[-k]
        assert tuple(r.body.position) == (x, y)  # exactly back at the point, one a tick
        assert (r.heading, r.speed) == (heading, speed)  # as it was before that movement
        assert r.stats.retrace_ticks == k
        assert world.retracing(0) == (k < 10)
        assert world.senses()[0].heading == heading  # what the brain is told
        if k < 10:
            world.step({0: act(world, turn=-15.0, speed_step=1)})
    assert tuple(r.body.position) == poses[2][:2] and r.heading == poses[2][2]
    assert r.stats.distance == pytest.approx(odometer + sum(driven[2:]))  # the path back
    # Over: the next act drives as usual from the restored heading and speed.
    world.step({0: act(world, turn=5.0, speed_step=0)})
    assert r.heading == pytest.approx((poses[2][2] - 5.0) % 360.0)
    assert r.stats.retrace_ticks == 10


def test_ticks_retrace_of_a_short_history_stops_when_it_runs_out():
    world = World(arena(), WorldConfig(retrace_mode="ticks"))
    r = world.add_robot(0, Pose(400.0, 500.0, 0.0))
    poses = _drive_a_wiggly_path(world, r, moves=3)
    world.step({0: act(world, speed_step=0, retrace=10)})
    world.step({0: act(world, speed_step=0)})
    world.step({0: act(world, speed_step=0)})
    assert tuple(r.body.position) == poses[0][:2] and r.heading == poses[0][2]
    assert not world.retracing(0) and r.stats.retrace_ticks == 3
    world.step({0: act(world, turn=0.0, speed_step=0)})  # nothing left: it moves as usual
    assert r.body.position.x > poses[0][0]


def test_ticks_retrace_is_driven_through_the_physics_so_robots_block_it():
    world = World(arena(), WorldConfig(retrace_mode="ticks"))
    r = world.add_robot(0, Pose(400.0, 500.0, 0.0))
    for _ in range(10):
        world.step({0: act(world, speed_step=0)})  # 2 d.u. a step along +x, to 420
    # Robot 1 comes up behind, along the same line, into the path being retraced.
    other = world.add_robot(1, Pose(400.0 - 2 * 35.0 - 10.0, 500.0, 0.0))
    world.step({0: act(world, speed_step=0, retrace=10), 1: act(world, 1, speed_step=0)})
    events = []
    for _ in range(9):
        events += [e.kind for e in world.senses()[0].events]
        world.step({0: act(world, speed_step=0), 1: act(world, 1, speed_step=0)})
    assert CONTACT in events and r.stats.retrace_ticks == 10
    # It did not drive through robot 1, nor jump onto it: it stopped short of 400.
    assert r.body.position.x > 401.0
    assert r.body.position.x - other.body.position.x > 2 * 35.0 - 1.0


def test_jump_retrace_keeps_the_heading_and_ignores_nothing():
    world = World(arena())  # the default
    assert world.config.retrace_mode == "jump"
    r = world.add_robot(0, Pose(400.0, 500.0, 30.0))
    poses = _drive_a_wiggly_path(world, r)
    heading = r.heading
    world.step({0: act(world, turn=15.0, speed_step=0, retrace=10)})
    assert tuple(r.body.position) == pytest.approx(poses[2][:2])  # in one tick
    assert r.heading == (heading - 15.0) % 360.0  # the act's turn applies, nothing undone
    assert r.stats.retrace_ticks == 0 and not world.retracing(0)


def test_unknown_modes_are_refused_naming_the_choices():
    with pytest.raises(ValueError, match="retrace_mode 'back'.*jump"):
        WorldConfig(retrace_mode="back")
    with pytest.raises(ValueError, match="capture_mode 'near'.*light"):
        WorldConfig(capture_mode="near")
    with pytest.raises(ValueError, match="capture_light_threshold 501"):
        WorldConfig(capture_light_threshold=501)


# -- a reading of 3.1.3.1.2: capture_mode "light" -----------------------------------------

def _light_after_one_step(config, start):
    world = World(arena(targets=((700.0, 500.0), (100.0, 100.0))), config)
    world.add_robot(0, start)
    world.step({0: act(world, speed_step=-1)})
    return world


def test_light_capture_fires_at_the_threshold_and_not_below():
    start = Pose(520.0, 500.0, 0.0)  # facing target 0, 180 d.u. ahead: far beyond 50
    probe = _light_after_one_step(WorldConfig(), start)
    assert not probe.robots[0].events  # "centre": no capture this far out
    brightest = max(probe.senses()[0].light)
    at = _light_after_one_step(WorldConfig(capture_mode="light",
                                           capture_light_threshold=brightest), start)
    (event,) = at.robots[0].events
    assert event.kind == CAPTURE and event.target == 0 and max(event.light) == brightest
    assert at.robots[0].target == 1 and at.robots[0].stats.captures == 1
    above = _light_after_one_step(WorldConfig(capture_mode="light",
                                              capture_light_threshold=brightest + 1), start)
    assert not above.robots[0].events and above.robots[0].target == 0


def test_light_capture_default_threshold_is_the_head_on_peak_of_legacys_light():
    from antnav.world.sensing import facing_light_peak, facing_light_reading

    # The threshold (456) was chosen for legacy's light model, light halving at 200 d.u.
    legacy_light = BodyConfig(light_half_distance=200.0, light_exponent=1.0)
    config = WorldConfig(capture_mode="light", body=legacy_light)
    reading, distance = facing_light_peak(config.body)
    assert reading == config.capture_light_threshold and 60 < distance < 75
    assert facing_light_reading(config.capture_radius, config.body) < reading
    # Driving straight at its target, the robot is captured about 67 d.u. from it.
    world = World(arena(targets=((700.0, 500.0), (100.0, 100.0))), config)
    r = world.add_robot(0, Pose(560.0, 500.0, 0.0))
    while not r.stats.captures and world.tick < 400:  # at 0.5 d.u. a step
        x_before = r.body.position.x
        world.step({0: act(world, speed_step=-1)})
    assert r.stats.captures == 1 and 700.0 - x_before > 60.0
    assert 700.0 - r.body.position.x < 75.0


def test_steering_diagnostic_counts_turns_towards_the_target():
    from antnav.world.scenario import load_scenario

    world = World(load_scenario("fig6b"), seed=1)
    robot = world.add_robot(0)
    tx, ty = world.scenario.targets[robot.target].x, world.scenario.targets[robot.target].y
    x, y = robot.body.position
    # Face 90 degrees to the right of the target: it lies to the left, a left turn (< 0) is towards.
    robot.heading = (math.degrees(math.atan2(ty - y, tx - x)) - 90.0) % 360.0
    world.step({0: Act(tick=0, robot=0, turn=-5.0, speed_step=0, retrace=0, events=[])})
    world.step({0: Act(tick=1, robot=0, turn=5.0, speed_step=0, retrace=0, events=[])})
    stats = world.robots[0].stats
    assert (stats.steering_ticks, stats.steering_toward) == (2, 1)
    assert world.totals()["steering_share"] == 0.5
