"""Transport floor: antnav's lockstep message pattern over Zenoh, with all computation removed.

Per tick a hub "world" (router) publishes one ~200-byte msgpack Sense-like message to every
robot on ``<root>/robot/<id>/sense``; each robot (client) does one ``get`` on
``<root>/pheromone/read``, answered by a "store" (client) with a ~40-byte reply, and then
publishes a ~60-byte Act on ``<root>/robot/<id>/act``; the hub waits for every robot's Act of
the tick before the next one. No physics, no sensing, no brain: a full antnav run cannot beat
the ticks/s this reaches, and should stay close to it.

    python bench/floor.py [--robots 5] [--ticks 1000] [--warmup 50]

prints one JSON line, e.g. ``{"robots": 5, "ticks": 1000, "ticks_per_s": 712.3, ...}``.
Every role is its own OS process, started with ``subprocess`` (never fork: docs/ZENOH.md);
``--role`` is internal. ``run_floor()`` is what ``bench/bench.py`` calls.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgpack
import zenoh

from antnav.base.protocol import Keys
from antnav.base.transport import (
    PARENT_ENV,
    exit_with_parent,
    free_port,
    open_session,
    use_one_zenoh_thread,
    zenoh_config,
)

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Variant:
    """How the floor's processes are wired; the defaults are antnav's own (the world is
    the router hub, Python callbacks feed queues, the world fetches every reading of a tick
    in one query, as antnav's protocol does)."""

    topology: str = "hub"  # "hub": world is the router; "router": a router process of its own;
    # "direct": hub as usual, but robots are peers with a link of their own to the store
    # "antnav": robots take senses from zenoh's FifoChannel, world and store use callbacks
    # feeding a queue (as antnav's processes do); "callback" or "channel": everyone that way
    handler: str = "antnav"
    reads: str = "world"  # one batched read per tick by the world; "robot": one per robot
    consolidation: str = "none"  # as robot/node.py; "auto": zenoh's default (waits for the end)
    threads: str = "one"  # zenoh on one thread per process, as antnav's; "default": zenoh's

    def args(self) -> list[str]:
        return ["--topology", self.topology, "--handler", self.handler, "--reads", self.reads,
                "--consolidation", self.consolidation, "--threads", self.threads]

    def querier(self, session: Any, key: str) -> Any:
        extra = ({"consolidation": zenoh.ConsolidationMode.NONE}
                 if self.consolidation == "none" else {})
        return session.declare_querier(key, timeout=QUERY_TIMEOUT_S, **extra)


QUERY_TIMEOUT_S = 2.0  # the robot node's own querier timeout (robot/node.py)
TICK_TIMEOUT_S = 10.0  # the hub gives up when a tick's Acts take longer than this
IDLE_TIMEOUT_S = 120.0  # robots and the store exit when nothing arrives for this long
# Senses and acts as the world and robots send them: BLOCK, since with zenoh's default DROP a
# message that waits ~1 ms for its link is lost (seen through a router on a loaded machine).
BLOCK = zenoh.CongestionControl.BLOCK
SENSE_BYTES = 200


def _pack(obj: dict[str, Any]) -> bytes:
    return msgpack.packb(obj, use_bin_type=True)


def _sense_fields(tick: int, robot: int) -> dict[str, Any]:
    return {"v": 1, "tick": tick, "robot": robot, "ir": [466, 160, 0, 0, 160, 466, 0, 0],
            "light": [50, 101, 90, 65, 8, 0, 0, 0], "x": 397.51, "y": 500.02,
            "heading": 90.5, "speed": 2.0, "target": 0, "events": [], "pad": b""}


# A real Sense is ~120 bytes, more with events; pad to ~SENSE_BYTES (ticks vary it by a few).
_PAD = b"\0" * max(0, SENSE_BYTES - len(_pack(_sense_fields(0, 0))) - 1)


def _sense(tick: int, robot: int) -> bytes:
    msg = _sense_fields(tick, robot)
    msg["pad"] = _PAD
    return _pack(msg)


def _act(tick: int, robot: int) -> bytes:
    return _pack({"v": 1, "tick": tick, "robot": robot, "turn": 9.5, "speed_step": -1,
                  "retrace": 0, "events": []})


def _finished() -> bytes:
    return _pack({"v": 1, "state": "finished"})


# -- roles ------------------------------------------------------------------------------


def world_role(endpoint: str, keys: Keys, robots: int, ticks: int, warmup: int,
               start_timeout_s: float, variant: Variant) -> dict[str, Any]:
    """The hub: waits for the store and every robot, plays warmup + ticks lockstep ticks."""
    inbox: queue.SimpleQueue[tuple[str, Any]] = queue.SimpleQueue()
    put = inbox.put
    session = (open_session("router", listen=[endpoint]) if variant.topology != "router"
               else open_session("client", connect=[endpoint]))
    with session as s:
        # Callbacks only enqueue (docs/ZENOH.md); this thread does all the work.
        if variant.handler == "channel":  # acts wait in zenoh's own channel, no Python callback
            acts = s.declare_subscriber(keys.act_all)
        else:
            acts = s.declare_subscriber(keys.act_all,
                                        lambda smp: put(("act", smp.payload.to_bytes())))
        batch_read = (variant.querier(s, keys.pheromone_read)
                      if variant.reads == "world" else None)
        alive = s.liveliness().declare_subscriber(
            f"{keys.root}/alive/**", history=True,
            handler=lambda smp: put(("alive", (str(smp.key_expr), smp.kind))))
        token = s.liveliness().declare_token(keys.world_alive)
        status = s.declare_publisher(keys.world_status)
        pubs = [s.declare_publisher(keys.sense(rid), express=True, congestion_control=BLOCK)
                for rid in range(robots)]
        present: set[str] = set()
        wanted = {keys.pheromone_alive} | {keys.robot_alive(rid) for rid in range(robots)}

        def on_alive(item: tuple[str, Any]) -> None:
            key, kind = item
            if kind == zenoh.SampleKind.PUT:
                present.add(key)
            else:
                present.discard(key)

        try:
            deadline = time.monotonic() + start_timeout_s
            while not wanted <= present:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise TimeoutError(f"not up within {start_timeout_s:.0f} s: "
                                       f"{sorted(wanted - present)}")
                try:
                    kind, item = inbox.get(timeout=min(remaining, 0.5))
                except queue.Empty:
                    continue
                if kind == "alive":
                    on_alive(item)

            started = 0.0
            for tick in range(warmup + ticks):
                if tick == warmup:
                    started = time.perf_counter()
                if batch_read is not None:  # one query for every robot's reading
                    query = {"v": 1, "tick": tick, "robots": list(range(robots)),
                             "x": [397.5] * robots, "y": [500.0] * robots}
                    for reply in batch_read.get(payload=_pack(query)):
                        if reply.ok is not None:
                            msgpack.unpackb(reply.ok.payload.to_bytes())
                            break
                for rid, pub in enumerate(pubs):
                    pub.put(_sense(tick, rid))
                answered: set[int] = set()
                if variant.handler == "channel":
                    while len(answered) < robots:
                        act = msgpack.unpackb(acts.recv().payload.to_bytes())
                        if act["tick"] == tick:
                            answered.add(int(act["robot"]))
                    continue
                tick_deadline = time.monotonic() + TICK_TIMEOUT_S
                while len(answered) < robots:
                    remaining = tick_deadline - time.monotonic()
                    if remaining <= 0:
                        raise TimeoutError(f"tick {tick}: no act from robots "
                                           f"{sorted(set(range(robots)) - answered)}")
                    try:
                        kind, item = inbox.get(timeout=remaining)
                    except queue.Empty:
                        continue
                    if kind == "act":
                        act = msgpack.unpackb(item)
                        if act["tick"] == tick:
                            answered.add(int(act["robot"]))
                    elif kind == "alive":
                        on_alive(item)
                        if not wanted <= present:
                            raise RuntimeError(f"tick {tick}: {sorted(wanted - present)} left")
            wall = time.perf_counter() - started
        finally:
            # Tell the others to go, and give them a moment to leave before closing the router.
            status.put(_finished())
            for pub in pubs:  # channel robots wait on their sense key alone
                pub.put(_finished())
            leave_by = time.monotonic() + 5.0
            while present & wanted and time.monotonic() < leave_by:
                try:
                    kind, item = inbox.get(timeout=0.1)
                except queue.Empty:
                    continue
                if kind == "alive":
                    on_alive(item)
            for entity in (token, alive, acts, status, *pubs):
                entity.undeclare()
    return {"robots": robots, "ticks": ticks, "warmup": warmup, "wall_s": round(wall, 4),
            "ticks_per_s": round(ticks / wall, 1) if wall > 0 else None}


def _follow_world(s: Any, keys: Keys, put: Any) -> list[Any]:
    """Subscriptions that turn "the run is over" (finished status, world gone) into "stop"."""
    def on_world(smp: Any) -> None:
        if smp.kind == zenoh.SampleKind.DELETE:
            put(("stop", None))

    return [s.declare_subscriber(keys.world_status, lambda smp: put(("stop", None))),
            s.liveliness().declare_subscriber(keys.world_alive, handler=on_world)]


def _session(role: str, endpoint: str, variant: Variant) -> Any:
    """A robot's or the store's session. ``direct``: peers (gossip off, so robots do not
    link to each other), the store listening on the hub's port + 1, robots linked to both."""
    if variant.topology != "direct":
        return open_session("client", connect=[endpoint])
    host, port = endpoint.rsplit(":", 1)
    store_at = f"{host}:{int(port) + 1}"
    if role == "store":
        conf = zenoh_config("peer", listen=[store_at], connect=[endpoint])
    else:
        conf = zenoh_config("peer", connect=[endpoint, store_at])
    conf.insert_json5("scouting/gossip/enabled", "false")
    return zenoh.open(conf)


def robot_role(endpoint: str, keys: Keys, robot: int, variant: Variant) -> None:
    """On each sense: one pheromone read (get, waiting for the reply), then one Act."""
    inbox: queue.SimpleQueue[tuple[str, Any]] = queue.SimpleQueue()
    put = inbox.put
    exit_with_parent(lambda: put(("stop", None)))
    if variant.handler in ("channel", "antnav"):
        exit_with_parent(lambda: os._exit(0))
        _robot_channel(endpoint, keys, robot, variant)
        return
    with _session("robot", endpoint, variant) as s:
        declared = [s.declare_subscriber(keys.sense(robot),
                                         lambda smp: put(("sense", smp.payload.to_bytes()))),
                    *_follow_world(s, keys, put)]
        act = s.declare_publisher(keys.act(robot), express=True, congestion_control=BLOCK)
        read = variant.querier(s, keys.pheromone_read)
        # Presence last, as in the protocol: the hub only sends once our subscriber exists.
        token = s.liveliness().declare_token(keys.robot_alive(robot))
        try:
            while True:
                kind, payload = inbox.get(timeout=IDLE_TIMEOUT_S)
                if kind == "stop":
                    break
                sense = msgpack.unpackb(payload)
                tick = sense["tick"]
                if variant.reads == "robot":
                    _read_one(read, tick, robot, sense)
                act.put(_act(tick, robot))
        except queue.Empty:
            print(f"robot {robot}: idle for {IDLE_TIMEOUT_S:.0f} s; exiting", file=sys.stderr)
        finally:
            token.undeclare()
            for entity in (*declared, act, read):
                entity.undeclare()


def _read_one(read: Any, tick: int, robot: int, sense: dict[str, Any]) -> None:
    query = {"v": 1, "tick": tick, "robot": robot, "x": sense["x"], "y": sense["y"]}
    for reply in read.get(payload=_pack(query)):
        if reply.ok is not None:
            msgpack.unpackb(reply.ok.payload.to_bytes())
            break


def _robot_channel(endpoint: str, keys: Keys, robot: int, variant: Variant) -> None:
    """The robot with senses waiting in zenoh's channel: ``recv()`` blocks without the GIL,
    and no Python callback runs on zenoh's threads. It stops on a "finished" sense."""
    with _session("robot", endpoint, variant) as s:
        senses = s.declare_subscriber(keys.sense(robot))
        act = s.declare_publisher(keys.act(robot), express=True, congestion_control=BLOCK)
        read = variant.querier(s, keys.pheromone_read)
        token = s.liveliness().declare_token(keys.robot_alive(robot))
        try:
            while True:
                sense = msgpack.unpackb(senses.recv().payload.to_bytes())
                if sense.get("state") == "finished":
                    break
                tick = sense["tick"]
                if variant.reads == "robot":
                    _read_one(read, tick, robot, sense)
                act.put(_act(tick, robot))
        finally:
            for entity in (token, senses, act, read):
                entity.undeclare()


def store_role(endpoint: str, keys: Keys, variant: Variant) -> None:
    """Answers every pheromone read with a ~40-byte reading."""
    inbox: queue.SimpleQueue[tuple[str, Any]] = queue.SimpleQueue()
    put = inbox.put
    exit_with_parent(lambda: put(("stop", None)))
    with _session("store", endpoint, variant) as s:
        declared = [s.declare_queryable(keys.pheromone_read, lambda q: put(("query", q))),
                    *_follow_world(s, keys, put)]
        token = s.liveliness().declare_token(keys.pheromone_alive)
        try:
            while True:
                kind, query = inbox.get(timeout=IDLE_TIMEOUT_S)
                if kind == "stop":
                    break
                with query:  # finishes the query whatever happens (docs/ZENOH.md)
                    payload = query.payload
                    q = msgpack.unpackb(payload.to_bytes()) if payload else {"tick": 0}
                    one = {"v": 1, "tick": q["tick"], "kind": "attractive", "concentration": 12}
                    if "robots" in q:  # the world's batched read: one reading per robot
                        reply = {"v": 1, "tick": q["tick"], "readings": [one] * len(q["robots"])}
                    else:
                        reply = one
                    query.reply(keys.pheromone_read, _pack(reply))
        except queue.Empty:
            print(f"store: idle for {IDLE_TIMEOUT_S:.0f} s; exiting", file=sys.stderr)
        finally:
            token.undeclare()
            for entity in declared:
                entity.undeclare()
            # Finish anything still queued, so no robot waits for its timeout.
            while True:
                try:
                    kind, query = inbox.get_nowait()
                except queue.Empty:
                    break
                if kind == "query":
                    query.drop()


# -- orchestration ----------------------------------------------------------------------


@contextmanager
def sigint_deferred() -> Iterator[None]:
    """Ignore Ctrl-C while cleaning up (main thread only), so a second Ctrl-C cannot leave
    processes behind; the caller's KeyboardInterrupt, if any, is already under way."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def stop_processes(procs: list[subprocess.Popen], grace_s: float = 5.0) -> None:
    """SIGTERM whatever still runs, then SIGKILL what ignores it; reaps every process."""
    with sigint_deferred():
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        for p in procs:
            try:
                p.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def run_floor(robots: int, ticks: int, warmup: int = 50, log_dir: Path | None = None,
              timeout_s: float | None = None, variant: Variant = Variant()) -> dict[str, Any]:
    """Spawn hub, store and ``robots`` robots; return the hub's result (``ticks_per_s``...).

    Each process's stdout/stderr go to files in ``log_dir`` (default: a temporary folder,
    removed after a successful run). Raises RuntimeError when the hub fails, TimeoutError
    when the run overruns; every process is stopped whatever happens (Ctrl-C included).
    """
    if robots < 1 or ticks < 1 or warmup < 0:
        raise ValueError("need robots >= 1, ticks >= 1, warmup >= 0")
    endpoint = f"tcp/127.0.0.1:{free_port()}"  # direct: the store listens on its port + 1
    ns = f"benchfloor-{os.getpid()}-{uuid.uuid4().hex[:8]}"  # unique per run
    start_timeout = 60.0 + 0.5 * robots
    if timeout_s is None:
        timeout_s = start_timeout + 30.0 + (warmup + ticks) * robots * 0.01
    logs = log_dir or Path(tempfile.mkdtemp(prefix="antnav-floor-"))
    logs.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    env[PARENT_ENV] = str(os.getpid())  # children stop if we die
    common = ["--endpoint", endpoint, "--namespace", ns, *variant.args()]
    procs: list[subprocess.Popen] = []

    def spawn(name: str, *args: str) -> subprocess.Popen:
        with open(logs / f"{name}.out", "wb") as out, open(logs / f"{name}.err", "wb") as err:
            # Own session: a terminal's Ctrl-C reaches only us, and we stop them in order.
            p = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), *args, *common],
                                 cwd=ROOT, env=env, stdin=subprocess.DEVNULL, stdout=out,
                                 stderr=err, start_new_session=True)
        procs.append(p)
        return p

    ok = False
    router = None
    try:
        if variant.topology == "router":
            with open(logs / "router.err", "wb") as err:
                router = subprocess.Popen(
                    [sys.executable, "-m", "antnav.router", "--listen", endpoint,
                     "--log-level", "WARNING"], cwd=ROOT, env=env, stdin=subprocess.DEVNULL,
                    stdout=err, stderr=err, start_new_session=True)
            procs.append(router)
        world = spawn("world", "--role", "world", "--robots", str(robots), "--ticks", str(ticks),
                      "--warmup", str(warmup), "--start-timeout", str(start_timeout))
        spawn("store", "--role", "store")
        for rid in range(robots):
            spawn(f"robot-{rid}", "--role", "robot", "--id", str(rid))
        try:
            code = world.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            raise TimeoutError(f"floor run ({robots} robots) overran {timeout_s:.0f} s; "
                               f"logs in {logs}") from None
        lines = (logs / "world.out").read_text().strip().splitlines()
        if code != 0 or not lines:
            err = (logs / "world.err").read_text().strip().splitlines()[-1:]
            raise RuntimeError(f"floor hub exited with code {code}; logs in {logs}: "
                               + " | ".join(err))
        result: dict[str, Any] = json.loads(lines[-1])
        # The others leave on the hub's "finished"; give them a moment before stopping them.
        deadline = time.monotonic() + 5.0
        roles = [p for p in procs if p is not router]  # the router stays until stopped
        while any(p.poll() is None for p in roles) and time.monotonic() < deadline:
            time.sleep(0.05)
        result["stragglers"] = sum(p.poll() is None for p in roles)  # should be 0
        ok = True
        return result
    except KeyboardInterrupt:
        ok = True  # nothing failed: the logs are of no use
        raise
    finally:
        stop_processes(procs)
        if ok and log_dir is None:
            shutil.rmtree(logs, ignore_errors=True)


# -- command line -----------------------------------------------------------------------


def _int_at_least(lowest: int):
    """An argparse type: an integer >= ``lowest``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < lowest:
            raise argparse.ArgumentTypeError(f"must be at least {lowest}, got {value}")
        return value
    return parse


positive = _int_at_least(1)
_non_negative = _int_at_least(0)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python bench/floor.py", description=__doc__.split("\n")[0])
    p.add_argument("--robots", type=positive, default=5, help="robot processes (default 5)")
    p.add_argument("--ticks", type=positive, default=1000, help="timed ticks (default 1000)")
    p.add_argument("--warmup", type=_non_negative, default=50,
                   help="ticks played before timing starts (default 50)")
    p.add_argument("--topology", choices=("hub", "router", "direct"), default="hub",
                   help="hub: the world is the Zenoh router (antnav's way); router: a "
                        "router process of its own, everyone its client; direct: robots "
                        "and store are peers with links of their own")
    p.add_argument("--handler", choices=("antnav", "callback", "channel"), default="antnav",
                   help="antnav: robots recv() senses from zenoh's FifoChannel, world and "
                        "store use Python callbacks feeding a queue (antnav's way); callback "
                        "or channel: every process that way")
    p.add_argument("--reads", choices=("robot", "world"), default="world",
                   help="world: the world fetches all readings in one query per tick "
                        "(antnav's way); robot: each robot asks for its own")
    p.add_argument("--consolidation", choices=("auto", "none"), default="none",
                   help="the robots' querier: none (replies as they arrive, antnav's way) or "
                        "auto (zenoh's default)")
    p.add_argument("--threads", choices=("one", "default"), default="one",
                   help="one: every process runs zenoh on one thread (antnav's way, "
                        "antnav.base.transport.use_one_zenoh_thread); default: zenoh's own "
                        "runtimes")
    p.add_argument("--role", choices=("run", "world", "robot", "store"), default="run",
                   help=argparse.SUPPRESS)
    p.add_argument("--endpoint", help=argparse.SUPPRESS)
    p.add_argument("--namespace", default="", help=argparse.SUPPRESS)
    p.add_argument("--id", type=_non_negative, default=0, help=argparse.SUPPRESS)
    p.add_argument("--start-timeout", type=float, default=60.0, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    variant = Variant(args.topology, args.handler, args.reads, args.consolidation, args.threads)
    if args.role == "run":
        try:
            print(json.dumps(run_floor(args.robots, args.ticks, args.warmup,
                                       variant=variant) | {"variant": variant.args()}),
                  flush=True)
        except KeyboardInterrupt:
            print("interrupted; every process has been stopped", file=sys.stderr)
            return 130
        except (RuntimeError, TimeoutError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
        return 0
    if not args.endpoint:
        p.error(f"--role {args.role} needs --endpoint")
    if variant.threads == "one":
        use_one_zenoh_thread()
    keys = Keys(args.namespace)
    if args.role == "world":
        result = world_role(args.endpoint, keys, args.robots, args.ticks, args.warmup,
                            args.start_timeout, variant)
        print(json.dumps(result), flush=True)
    elif args.role == "robot":
        robot_role(args.endpoint, keys, args.id, variant)
    else:
        store_role(args.endpoint, keys, variant)
    return 0


if __name__ == "__main__":
    sys.exit(main())
