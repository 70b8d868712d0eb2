"""A planned run as separate processes over Zenoh: the world, the pheromone store, a process
per robot (and the viewer, the ROS 2 side when asked), watched until the world has written
its results; a store, world or (in lockstep) robot that dies mid-run is restarted from its
state on disk (docs/RELIABILITY.md)."""

from __future__ import annotations

import json
import logging
import queue
import signal
import time
import uuid
import warnings
from pathlib import Path
from typing import TextIO

import zenoh

from antnav.base.protocol import Keys, ProtocolError, Status, encode_control
from antnav.base.transport import GAVE_UP, Rejections, free_port, new_zid, open_session
from antnav.ros2 import launching as ros2
from antnav.runs import PartialRunWarning, Run, draw_field_png
from antnav.world import results

from . import exposure
from .options import LaunchOptions
from .plan import LaunchError, Plan
from .processes import Child, Processes
from .progress import ProgressArg, Reporter, progress_for, waiting_text
from .sigint import on_sigint

log = logging.getLogger("launch")

STOP_GRACE_S = 30.0


# chosen: a process that keeps dying is not restarted forever; 5 is far above what a
# run meets by accident and still ends a crash loop within a minute.
MAX_RESTARTS = 5


class Supervisor:
    """The world and the store of a distributed run, restarted when they die mid-run, the
    launcher's robots too when their seats are kept (``robots``: the children to restart, by
    id; empty when not), and the viewer, whose failure ends the run (a recording world waits
    for it)."""

    def __init__(self, procs: Processes, world: Child, store: Child | None, out: Path,
                 progress: Reporter, viewer: Child | None = None,
                 robots: dict[int, Child] | None = None) -> None:
        self.procs, self.world, self.store = procs, world, store
        self.out, self.progress, self.viewer = out, progress, viewer
        self.robots: dict[int, Child] = dict(robots or {})
        self.failure: str | None = None  # why the launcher ended the run, if it did

    def supervise(self) -> None:
        """Restart a dead store at once (its state folder brings the field back) and a dead
        world from its checkpoint (robots wait for it). A world that ended by itself
        (exit 0, a bad command line, no checkpoint yet) is left alone."""
        if self.store is not None and not self.store.alive and self.world.alive:
            code = self.store.process.returncode
            if self.store.restarts < MAX_RESTARTS:
                self.progress.message(f"the pheromone store died (exit {code}); restarting it")
                self.store = self.procs.restart(self.store)
            elif self.store.restarts == MAX_RESTARTS:
                self.progress.message(f"the pheromone store died {MAX_RESTARTS + 1} times; "
                                      f"not restarting it again")
                self.store.restarts += 1
        if not self.world.alive and self.world_should_restart():
            code = self.world.process.returncode
            self.progress.message(f"the world died (exit {code}); restarting it from its "
                                  f"last checkpoint")
            self.world = self.procs.restart(self.world, "--resume")
        if self.world.alive:
            for rid, robot in list(self.robots.items()):
                if not robot.alive:
                    self._robot_died(rid, robot)

    def _robot_died(self, rid: int, robot: Child) -> None:
        """Restart a robot that was killed or crashed: it replays its journal and goes on
        from the tick the world waits for. One that ended by itself is left alone: it
        finished or left (exit 0), was given a bad command line (2) or gave up (3)."""
        code = robot.process.returncode
        if code in (0, 2, GAVE_UP):
            del self.robots[rid]
            return
        how = f"signal {-code}" if code < 0 else f"exit {code}"
        if robot.restarts < MAX_RESTARTS:
            self.progress.message(f"robot {rid} died ({how}); restarting it "
                                  f"(restart {robot.restarts + 1} of {MAX_RESTARTS})")
            self.robots[rid] = self.procs.restart(robot)
        else:
            self.progress.message(f"robot {rid} died {MAX_RESTARTS + 1} times; not restarting "
                                  f"it again (the world keeps its seat)")
            del self.robots[rid]

    def viewer_failed(self) -> bool:
        """Whether the viewer died with an error (its reason kept in ``failure``)."""
        viewer = self.viewer
        if viewer is None or viewer.alive or viewer.process.returncode == 0:
            return False
        self.failure = (f"the viewer failed: {self.procs.last_error(viewer)}"
                        if self.failure is None else self.failure)
        return True

    def world_should_restart(self) -> bool:
        code = self.world.process.returncode
        # A world that gave up (--give-up-after) ended the run on purpose.
        return (code not in (0, 2, GAVE_UP) and self.world.restarts < MAX_RESTARTS
                and (self.out / results.CHECKPOINT_FILE).exists())


def _connect(exposed: exposure.Exposure, swarm: Supervisor, interrupted: dict):
    """The launcher's session to its world, tried while the world runs: a short run may end
    before the launcher gets in, and then its results say all there is (None)."""
    while swarm.world.alive and not interrupted["count"] and not swarm.viewer_failed():
        try:
            return open_session("client", connect=[exposed.connect],
                                settings=exposed.session_settings(), connect_timeout_s=0.5)
        except zenoh.ZError as exc:
            log.debug("world not reachable yet: %s", exc)
    return None


def _watch(session, keys: Keys, swarm: Supervisor, progress: Reporter, interrupted: dict,
           own_robots: int) -> bool:
    """Show the world's progress until it says it has finished (True: its results are
    written) or exits for good, restarting what dies; on Ctrl-C ask the world to stop, on a
    second (or when it does not stop in time) kill it. Robots that attach by hand (ids from
    ``own_robots`` on) are announced as they come and go."""
    inbox: queue.SimpleQueue = queue.SimpleQueue()
    sub = session.declare_subscriber(keys.world_status,
                                     lambda s: inbox.put(("status", s.payload.to_bytes())))
    alive = session.liveliness().declare_subscriber(
        keys.robot_alive_all, history=True,
        handler=lambda s: inbox.put(("alive", (str(s.key_expr), s.kind))))
    stop_sent = finished = False
    shown_waiting = ""  # whom the progress line says the world waits for
    rejections = Rejections(log)
    while swarm.world.alive or (not stop_sent and swarm.world_should_restart()):
        if (interrupted["count"] or swarm.viewer_failed()) and not stop_sent:
            progress.message("stopping: asking the world to finish and write results")
            stop_sent, stop_at, asked_at = True, time.monotonic(), 0.0
        if stop_sent and time.monotonic() - asked_at > 1.0:
            # Again every second: a world still starting (compiling) has no control
            # subscriber yet, and a put nobody subscribes to is dropped.
            session.put(keys.world_control, encode_control("stop"))
            asked_at = time.monotonic()
        if interrupted["count"] > 1 or (stop_sent and
                                        time.monotonic() - stop_at > STOP_GRACE_S):
            progress.message("the world did not stop in time; killing every process")
            swarm.world.process.kill()
            break
        if not stop_sent:
            swarm.supervise()
        try:
            kind, payload = inbox.get(timeout=0.2)
        except queue.Empty:
            continue
        if kind == "alive":
            _announce(progress, payload, own_robots)
            continue
        try:
            status = Status.from_wire(payload)
        except ProtocolError as exc:
            rejections.reject("world/status", exc)
            continue
        waiting = waiting_text(status.missing)
        progress.update(status.tick, status.ticks_per_s, status.totals,
                        force=status.state == "finished" or waiting != shown_waiting,
                        waiting=waiting)
        shown_waiting = waiting
        if status.state == "finished":
            finished = True
            break
    progress.close()
    alive.undeclare()
    sub.undeclare()
    return finished


def _announce(progress: Reporter, alive: tuple[str, zenoh.SampleKind], own_robots: int) -> None:
    key, kind = alive
    try:
        rid = Keys.robot_of(key)
    except ProtocolError:
        return
    if rid >= own_robots:
        progress.message(f"robot {rid} {'attached' if kind == zenoh.SampleKind.PUT else 'left'}")


def _start_viewer(args: LaunchOptions, procs: Processes, exposed: exposure.Exposure,
                  level: list[str], progress: Reporter, recorder_zid: str):
    """The viewer process (``python -m antnav.viewer``) for --view and --record, or None."""
    if args.view is None and args.record is None:
        return None
    extra = ["--record", str(args.record.resolve()), "--zid", recorder_zid] \
        if args.record else []
    if args.view is None:
        extra.append("--no-serve")
    else:
        port = args.view or free_port()
        extra += ["--port", str(port)]
        progress.message(f"viewer: http://127.0.0.1:{port}/")
    if args.record:
        progress.message(f"recording to {args.record.resolve()}")
    if exposed.security is not None:  # it watches as the operator, who may read everything
        extra += ["--credentials", str(exposed.security.operator)]
    return procs.start("viewer", "antnav.viewer", "--connect", exposed.connect, "--exit-on-finish",
                       *extra, *level)


def run_distributed(args: LaunchOptions, plan: Plan, stream: TextIO, render: bool,
                     progress: ProgressArg) -> tuple[int, Run]:
    scenario, robots, ticks, out = plan.scenario, plan.robots, plan.ticks, plan.out
    # plan_run gives a distributed run its folder, and with it a scenario the world can read.
    assert out is not None and plan.scenario_arg is not None
    try:
        exposed = exposure.plan(args, robots, Keys(), out)
        _, host, port = exposure.parse_endpoint(exposed.listen)
        exposure.check_port_free(host, port)
    except exposure.ExposureError as exc:
        raise LaunchError(str(exc)) from None
    config_path = out / "run_config.json"
    # The world, the store and (through world/info) the robots take their values from it.
    config_path.write_text(json.dumps(plan.profile.run_config(), indent=2) + "\n")
    level = ["--log-level", args.log_level]
    procs = Processes(log_dir=out / "logs")
    shown = progress_for(progress, ticks, stream)
    interrupted = {"count": 0}

    def count_sigint(*_):
        interrupted["count"] += 1

    restore = on_sigint(count_sigint)
    # Every process of this run checks the world it reaches is this run's (world/info).
    run_id = uuid.uuid4().hex
    # The recorder's zenoh id, known to the world before it connects: the one listener whose
    # full link the world waits for (antnav.base.transport.listener_qos).
    recorder_zid = new_zid()
    give_up = ["--give-up-after", str(args.give_up_after)] if args.give_up_after else []
    try:
        world = procs.start("world", "antnav.world", *exposed.world_args(),
                            "--scenario", plan.scenario_arg,
                            "--robots", str(robots), "--ticks", str(ticks),
                            "--seed", str(plan.seed),
                            "--pheromone", "on" if plan.pheromone else "off",
                            "--out", str(out), "--run-config", str(config_path), *level,
                            "--checkpoint-every", str(args.checkpoint_every),
                            "--run-id", run_id,
                            *(["--every", str(plan.every)] if plan.every else []),
                            *(["--realtime", str(args.realtime)] if args.realtime else []),
                            *(["--presence-grace", str(args.presence_grace)]
                              if args.presence_grace is not None else []),
                            *(["--tick-deadline", str(args.tick_deadline)]
                              if args.tick_deadline is not None else []),
                            *give_up,
                            *(["--wait-recorder", "--recorder-zid", recorder_zid]
                              if args.record else []))
        # A --secure run's credentials are its own: no other run's world lets its store in
        # (and the store's access rules do not include world/info).
        store_run = [] if exposed.security else ["--run", run_id]
        store = procs.start("pheromone", "antnav.pheromone", *exposed.store_args(), *store_run,
                            "--state-dir", str(out / "store"),
                            # in lockstep a resumed world goes back to the field of its
                            # checkpoint (docs/RELIABILITY.md, "The world is killed")
                            *([] if args.realtime else
                              ["--rewind-every", str(args.checkpoint_every)]),
                            "--width", str(scenario.width), "--height", str(scenario.height),
                            "--run-config", str(config_path),
                            *level)
        own: dict[int, Child] = {}
        for rid in range(robots):
            if rid in ros2.driven(args):  # played by the ROS 2 drive, started below
                continue
            own[rid] = procs.start(f"robot-{rid}", "antnav.robot", *exposed.robot_args(rid),
                                   "--run", run_id, "--checkpoint-dir", str(out / "robots"),
                                   *give_up, *level)
        viewer = _start_viewer(args, procs, exposed, level, shown, recorder_zid)
        ros2.start(args, procs, exposed.connect, level, run_id, shown.message)
        # A robot that dies is restarted where its seat is kept for it: in lockstep, unless
        # --presence-grace lets the world go on without it (docs/RELIABILITY.md).
        keeps_seats = not args.realtime and args.presence_grace is None
        swarm = Supervisor(procs, world, store, out, shown, viewer,
                           robots=own if keeps_seats else None)
        session = _connect(exposed, swarm, interrupted)
        finished = False
        if session is not None:
            shown.message(f"world listening on {exposed.listen}; {len(procs.children)} "
                          f"processes started; "
                          f"{'waiting for robots: ' if robots == 0 else 'attach more with: '}"
                          f"{exposed.attach_hint(robots)}")
            with session:
                finished = _watch(session, Keys(), swarm, shown, interrupted, robots)
        elif swarm.world.alive:  # stopped (Ctrl-C, a failed viewer) before it got in
            swarm.world.process.send_signal(signal.SIGTERM)
        drawn = False
        if finished and viewer is None:
            # The world has its final field and its results written: the store can stop, and
            # the field be drawn, while the world and the robots exit.
            if swarm.store is not None and swarm.store.alive:
                swarm.store.process.send_signal(signal.SIGTERM)
            drawn = render and draw_field_png(out, scenario) is not None
        code = procs.wait(swarm.world, timeout=STOP_GRACE_S)
        if viewer is not None and code == 0:  # it fetches the final field, closes the file
            procs.wait(viewer, timeout=10.0)
        procs.terminate_all()  # what is left (the store) stops while the field is drawn
        if render and code == 0 and not drawn and (out / "summary.json").exists():
            draw_field_png(out, scenario)
    finally:
        procs.stop_all()
        restore()
        shown.close()
    if swarm.failure is not None:
        raise LaunchError(swarm.failure, code=1)
    summary_path = out / "summary.json"
    if code == GAVE_UP and summary_path.exists():
        partial = json.loads(summary_path.read_text())
        raise LaunchError(f"the world {procs.last_error(swarm.world)}",
                          code=GAVE_UP, note=f"partial results up to tick {partial['ticks']} "
                                             f"are in {summary_path}")
    if code != 0 or not summary_path.exists():
        note = None
        if summary_path.exists():
            partial = json.loads(summary_path.read_text())
            note = f"partial results up to tick {partial['ticks']} are in {summary_path}"
        raise LaunchError(f"the world failed (exit {code}): {procs.last_error(swarm.world)}",
                          code=1, note=note)
    with warnings.catch_warnings():  # a run stopped early says so in its own lines
        warnings.simplefilter("ignore", PartialRunWarning)
        run = Run.load(out, scenario)
    return (0 if run.summary["complete"] else 130), run
