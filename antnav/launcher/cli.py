"""``python launch.py``: run a swarm — pheromone store, world server and N robot processes."""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import queue
import signal
import sys
import threading
import time
import uuid
import warnings
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path
from typing import TextIO

import zenoh

from antnav.base.console import add_log_level
from antnav.base.protocol import Keys, ProtocolError, Status, encode_control
from antnav.base.settings import DEFAULT, ProfileError
from antnav.base.settings.files import builtin_names
from antnav.base.transport import Rejections, free_port, new_zid, open_session
from antnav.ros2 import launching as ros2
from antnav.runs import PartialRunWarning, Run
from antnav.world import results
from antnav.world.scenario import ScenarioError

from . import exposure
from .options import LaunchOptions
from .outputs import render_pheromone_png, run_config
from .plan import LaunchError, Plan, plan_run
from .processes import Child, Processes
from .progress import Progress, ProgressArg, progress_for

log = logging.getLogger("launch")

STOP_GRACE_S = 30.0


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python launch.py", description=__doc__)
    p.add_argument("--robots", type=int, default=None,
                   help="number of robot processes (default: the scenario's)")
    p.add_argument("--scenario", default="fig4",
                   help="built-in scenario (fig4, fig6a, fig6a-small-obstacle, fig6b) or a "
                        "scenario file")
    p.add_argument("--ticks", type=int, default=None,
                   help="ticks (iterations) to run (default: the scenario's)")
    p.add_argument("--seed", type=int, default=1, help="run seed (default 1)")
    p.add_argument("--profile", default=DEFAULT, metavar="NAME|FILE",
                   help="the reconstruction's values: a built-in profile ("
                        f"{', '.join(builtin_names())}) or a profile file (docs/CONFIG.md; "
                        "default %(default)s)")
    p.add_argument("--pheromone", choices=("on", "off"), default="on")
    p.add_argument("--out", type=Path, default=None,
                   help="results folder (default: a new folder under runs/)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the run a --out folder holds (default: refuse it)")
    p.add_argument("--every", type=int, default=LaunchOptions.every, metavar="N",
                   help="write series.csv: each robot's pose, speed, current target and "
                        "counters every N ticks (default: none)")
    p.add_argument("--inprocess", action="store_true",
                   help="run every component in this process, without Zenoh")
    p.add_argument("--realtime", type=float, default=None, metavar="HZ",
                   help="tick at a fixed wall-clock rate, applying each robot's latest command "
                        "(default: lockstep)")
    p.add_argument("--checkpoint-every", type=int, default=LaunchOptions.checkpoint_every,
                   metavar="TICKS",
                   help="ticks between the world's checkpoints, from which a crashed world "
                        "is restarted (default 1000; 0: never)")
    p.add_argument("--presence-grace", type=float, default=None, metavar="S",
                   help="seconds a robot whose presence went may take to come back before it "
                        "is declared gone (python -m antnav.world --presence-grace; default 5)")
    p.add_argument("--tick-deadline", type=float, default=None, metavar="S",
                   help="lockstep: a robot silent for S seconds coasts for that tick "
                        "(python -m antnav.world --tick-deadline; default: wait for every act)")
    p.add_argument("--port", type=int, default=LaunchOptions.port,
                   help="loopback port the world listens on (default: a free one)")
    add_log_level(p, LaunchOptions.log_level)
    exposure.add_arguments(p)
    p.add_argument("--view", type=int, nargs="?", const=0, default=None, metavar="PORT",
                   help="watch the run in the browser (page on 127.0.0.1, port PORT or a "
                        "free one; docs/VIEWER.md)")
    p.add_argument("--record", type=Path, default=None, metavar="FILE.mcap",
                   help="record every message of the run to an MCAP file (docs/VIEWER.md)")
    ros2.add_arguments(p)
    args = p.parse_args(argv)
    exposure.check_arguments(p, args)
    ros2.check_arguments(p, args)
    if args.robots is not None and args.robots < 0:
        p.error("--robots must be at least 0 (0: a world that robots attach to)")
    if args.realtime is not None and (args.inprocess or not 0 < args.realtime <= 10_000):
        p.error("--realtime needs the distributed mode and a rate in (0, 10000] Hz")
    if args.robots == 0 and args.inprocess:
        p.error("--robots 0 (a world robots attach to) needs the distributed mode, not --inprocess")
    if args.ticks is not None and args.ticks < 1:
        p.error(f"--ticks must be at least 1, got {args.ticks}")
    if args.seed < 0:
        p.error(f"--seed must be at least 0, got {args.seed}")
    if args.every < 0:
        p.error(f"--every must be at least 0 (0: no series), got {args.every}")
    if args.presence_grace is not None and not 0 <= args.presence_grace < float("inf"):
        p.error("--presence-grace must be a finite number of seconds >= 0")
    if args.tick_deadline is not None and not 0 < args.tick_deadline < float("inf"):
        p.error("--tick-deadline must be a finite number of seconds > 0")
    if args.checkpoint_every < 0:
        p.error("--checkpoint-every must be >= 0")
    if not 0 <= args.port <= 65535:
        p.error("--port must lie in 0..65535")
    if (args.view is not None or args.record is not None) and args.inprocess:
        p.error("--view and --record watch the distributed run's messages: not with --inprocess")
    if args.view is not None and not 0 <= args.view <= 65535:
        p.error("--view PORT must lie in 0..65535")
    if args.record is not None and args.record.suffix != ".mcap":
        p.error(f"--record {args.record}: the file name must end in .mcap")
    return args


def options_of(args: argparse.Namespace) -> LaunchOptions:
    """The distributed run's options from launch.py's flags."""
    return LaunchOptions(**{f.name: getattr(args, f.name) for f in fields(LaunchOptions)})


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=args.log_level,
                        format="%(asctime)s launch %(levelname)s %(message)s")
    try:
        plan = plan_run(scenario=args.scenario, profile=args.profile, robots=args.robots,
                        ticks=args.ticks, seed=args.seed, pheromone=args.pheromone == "on",
                        inprocess=args.inprocess, out=args.out, every=args.every,
                        auto_out=True, overwrite=args.overwrite, record=args.record)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except ProfileError as exc:
        print(f"error: --profile {exc}", file=sys.stderr)
        return 2
    except LaunchError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.code
    try:
        code, _ = execute(options_of(args), plan)
    except LaunchError as exc:
        print(f"error: {exc}", file=sys.stderr)
        if exc.note:
            print(exc.note, file=sys.stderr)
        return exc.code
    return code


def execute(options: LaunchOptions, plan: Plan, *, stream: TextIO | None = None,
            render: bool = True, progress: ProgressArg = True) -> tuple[int, Run]:
    """Run ``plan`` (in this process or as processes over Zenoh), write its results to
    ``plan.out`` (an in-process run without one writes nothing) and give the exit code (0,
    or 130 for a run stopped early) and the run. Raises LaunchError when the run cannot start
    or fails. ``stream``: where the lines about the run and its progress go (default
    stderr); ``render``: draw pheromone.png; ``progress``: as antnav.run takes it."""
    stream = stream or sys.stderr
    where = f"; results in {plan.out}" if plan.out is not None else ""
    print(f"antnav: scenario {plan.scenario.name}, {plan.robots} robots, {plan.ticks} ticks, "
          f"seed {plan.seed}, pheromone {'on' if plan.pheromone else 'off'}, profile "
          f"{plan.profile.name}, {'in-process' if plan.inprocess else 'distributed'}{where}",
          file=stream)
    if plan.inprocess:
        code, run = _run_inprocess(plan, stream, render, progress)
    else:
        code, run = _run_distributed(options, plan, stream, render, progress)
    summary = run.summary
    t = summary["totals"]
    ended = ("done" if summary["complete"] else
             f"stopped early at tick {summary['ticks']} of {plan.ticks}")
    written = f"; {plan.out / 'summary.json'}" if plan.out is not None else ""
    print(f"{ended}: {summary['ticks']} ticks at {summary['ticks_per_s']} ticks/s; "
          f"collisions {t['collisions']}, captures {t['captures']}, "
          f"monotony {t['monotony']}, intact trails {t['intact_trails']}, "
          f"mean distance {_fmt(t['mean_distance'])}{written}", file=stream)
    return code, run


def _on_sigint(handler: Callable) -> Callable[[], None]:
    """Install ``handler`` for SIGINT (Ctrl-C) and return what puts the previous one back.
    Python lets only the main thread install handlers: elsewhere (a caller's thread) Ctrl-C
    keeps its meaning there, and this does nothing."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous = signal.signal(signal.SIGINT, handler)
    return lambda: signal.signal(signal.SIGINT, previous)


# chosen: a process that keeps dying is not restarted forever; 5 is far above what a
# run meets by accident and still ends a crash loop within a minute.
MAX_RESTARTS = 5


class _Swarm:
    """The world and the store of a distributed run, restarted when they die mid-run, and the
    viewer, whose failure ends the run (a recording world waits for it)."""

    def __init__(self, procs: Processes, world: Child, store: Child | None, out: Path,
                 progress: Progress, viewer: Child | None = None) -> None:
        self.procs, self.world, self.store = procs, world, store
        self.out, self.progress, self.viewer = out, progress, viewer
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
        return (code not in (0, 2) and self.world.restarts < MAX_RESTARTS
                and (self.out / results.CHECKPOINT_FILE).exists())


def _connect(exposed: exposure.Exposure, swarm: _Swarm, interrupted: dict):
    """The launcher's session to its world, tried while the world runs: a short run may end
    before the launcher gets in, and then its results say all there is (None)."""
    while swarm.world.alive and not interrupted["count"] and not swarm.viewer_failed():
        try:
            return open_session("client", connect=[exposed.connect],
                                settings=exposed.session_settings(), connect_timeout_s=0.5)
        except zenoh.ZError as exc:
            log.debug("world not reachable yet: %s", exc)
    return None


def _watch(session, keys: Keys, swarm: _Swarm, progress: Progress, interrupted: dict,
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
        progress.update(status.tick, status.ticks_per_s, status.totals,
                        force=status.state == "finished")
        if status.state == "finished":
            finished = True
            break
    progress.close()
    alive.undeclare()
    sub.undeclare()
    return finished


def _announce(progress: Progress, alive: tuple[str, zenoh.SampleKind], own_robots: int) -> None:
    key, kind = alive
    try:
        rid = Keys.robot_of(key)
    except ProtocolError:
        return
    if rid >= own_robots:
        progress.message(f"robot {rid} {'attached' if kind == zenoh.SampleKind.PUT else 'left'}")


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.1f} d.u."


# -- in-process ---------------------------------------------------------------


def _run_inprocess(plan: Plan, stream: TextIO, render: bool,
                   progress: ProgressArg) -> tuple[int, Run]:
    from antnav.swarm import Swarm  # the simulation and numba: not for a distributed run

    swarm = Swarm(plan.scenario, plan.robots, plan.seed, plan.pheromone, plan.profile,
                  ticks=plan.ticks, every=plan.every)
    shown = progress_for(progress, plan.ticks, stream)
    started = time.perf_counter()

    def report(s: Swarm) -> None:
        elapsed = time.perf_counter() - started
        shown.update(s.tick, s.tick / elapsed if elapsed > 0 else 0.0, s.totals)

    swarm.observe(report, every=plan.profile.world.status_every)
    stop = {"now": False}
    restore = _on_sigint(lambda *_: stop.__setitem__("now", True))
    try:
        run = swarm.run(should_stop=lambda: stop["now"])
    finally:
        restore()
        shown.close()
    if plan.out is not None:
        swarm.write(plan.out, render=render)
        run = dataclasses.replace(run, out=plan.out)
    return (0 if run.summary["complete"] else 130), run


# -- distributed --------------------------------------------------------------


def _start_viewer(args: LaunchOptions, procs: Processes, exposed: exposure.Exposure,
                  level: list[str], progress: Progress, recorder_zid: str):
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


def _run_distributed(args: LaunchOptions, plan: Plan, stream: TextIO, render: bool,
                     progress: ProgressArg) -> tuple[int, Run]:
    scenario, robots, ticks, out = plan.scenario, plan.robots, plan.ticks, plan.out
    try:
        exposed = exposure.plan(args, robots, Keys(), out)
        _, host, port = exposure.parse_endpoint(exposed.listen)
        exposure.check_port_free(host, port)
    except exposure.ExposureError as exc:
        raise LaunchError(str(exc)) from None
    config_path = out / "run_config.json"
    # The world, the store and (through world/info) the robots take their values from it.
    config_path.write_text(json.dumps(run_config(plan.profile), indent=2) + "\n")
    level = ["--log-level", args.log_level]
    procs = Processes(log_dir=out / "logs")
    progress = progress_for(progress, ticks, stream)
    interrupted = {"count": 0}

    def on_sigint(*_):
        interrupted["count"] += 1

    restore = _on_sigint(on_sigint)
    # Every process of this run checks the world it reaches is this run's (world/info).
    run_id = uuid.uuid4().hex
    # The recorder's zenoh id, known to the world before it connects: the one listener whose
    # full link the world waits for (antnav.base.transport.listener_qos).
    recorder_zid = new_zid()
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
                            *(["--wait-recorder", "--recorder-zid", recorder_zid]
                              if args.record else []))
        # A --secure run's credentials are its own: no other run's world lets its store in
        # (and the store's access rules do not include world/info).
        store_run = [] if exposed.security else ["--run", run_id]
        store = procs.start("pheromone", "antnav.pheromone", *exposed.store_args(), *store_run,
                            "--state-dir", str(out / "store"),
                            "--width", str(scenario.width), "--height", str(scenario.height),
                            "--run-config", str(config_path),
                            *level)
        for rid in range(robots):
            if rid in ros2.driven(args):  # played by the ROS 2 drive, started below
                continue
            procs.start(f"robot-{rid}", "antnav.robot", *exposed.robot_args(rid), "--run", run_id,
                        "--checkpoint-dir", str(out / "robots"), *level)
        viewer = _start_viewer(args, procs, exposed, level, progress, recorder_zid)
        ros2.start(args, procs, exposed.connect, level, run_id, progress.message)
        swarm = _Swarm(procs, world, store, out, progress, viewer)
        session = _connect(exposed, swarm, interrupted)
        finished = False
        if session is not None:
            progress.message(f"world listening on {exposed.listen}; {len(procs.children)} "
                             f"processes started; "
                             f"{'waiting for robots: ' if robots == 0 else 'attach more with: '}"
                             f"{exposed.attach_hint(robots)}")
            with session:
                finished = _watch(session, Keys(), swarm, progress, interrupted, robots)
        elif swarm.world.alive:  # stopped (Ctrl-C, a failed viewer) before it got in
            swarm.world.process.send_signal(signal.SIGTERM)
        drawn = False
        if finished and viewer is None:
            # The world has its final field and its results written: the store can stop, and
            # the field be drawn, while the world and the robots exit.
            if swarm.store is not None and swarm.store.alive:
                swarm.store.process.send_signal(signal.SIGTERM)
            drawn = render and render_pheromone_png(out, scenario) is not None
        code = procs.wait(swarm.world, timeout=STOP_GRACE_S)
        if viewer is not None and code == 0:  # it fetches the final field, closes the file
            procs.wait(viewer, timeout=10.0)
        procs.terminate_all()  # what is left (the store) stops while the field is drawn
        if render and code == 0 and not drawn and (out / "summary.json").exists():
            render_pheromone_png(out, scenario)
    finally:
        procs.stop_all()
        restore()
        progress.close()
    if swarm.failure is not None:
        raise LaunchError(swarm.failure, code=1)
    summary_path = out / "summary.json"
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
