"""Zenoh session set-up and the small pieces every process shell shares."""

from __future__ import annotations

import ipaddress
import json
import logging
import os
import re
import secrets
import socket
import threading
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

import zenoh

from .protocol import Keys, ProtocolError, decode_map

log = logging.getLogger(__name__)

# The link lease is a network timeout, not a departure policy (docs/ZENOH.md): a 1 s lease made
# a 3 s SIGSTOP, a Wi-Fi gap or a flood starving keep-alives close links and drop robots. A
# killed process is seen at once anyway (its TCP link closes); who has left is the world's
# call (liveliness plus --presence-grace, docs/RELIABILITY.md). 10 s is zenoh's own default.
DEFAULT_LEASE_MS = 10_000
# The lockstep traffic (Sense, Act, reads, deposits, their replies, world/tick) goes ahead of
# everything else on a link (status, scenes, viewers, anything a stranger floods). All of it
# at one priority: a deposit must not overtake the world's tick or batched read it follows.
LOCKSTEP_PRIORITY = zenoh.Priority.INTERACTIVE_HIGH
# chosen: how long every process waits for its peers at start: the world for its robots,
# store and recorder, and every client for the hub it connects to. One figure for all, so
# no client gives up on a world the launcher still waits for (a cold first start under load
# compiles the world's kernels for tens of seconds). docs/HIL.md.
START_TIMEOUT_S = 60.0
# The exit code of a world or robot that gave up waiting (--give-up-after), and of a launcher
# whose run ended so: its results are partial, and no process is left waiting.
GAVE_UP = 3
# chosen: a client retries a hub that is not up yet every 0.1 s at first, then every 0.5 s
# at most (zenoh's default, 1 s doubling to 4 s, lost up to 4 s of every start).
CONNECT_RETRY = "{period_init_ms: 100, period_max_ms: 500, period_increase_factor: 2}"


def zenoh_config(mode: str = "client", listen: list[str] | None = None,
                 connect: list[str] | None = None, settings: dict[str, Any] | None = None,
                 connect_timeout_s: float = START_TIMEOUT_S) -> zenoh.Config:
    """A config with multicast scouting off and explicit endpoints (docs/ZENOH.md).

    ``settings`` maps further config paths to values (credentials, access control, TLS:
    see :mod:`antnav.base.security`)."""
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("transport/link/tx/lease", str(DEFAULT_LEASE_MS))
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps(listen))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(connect))
        # Keep retrying while the hub starts, rather than failing at once.
        conf.insert_json5("connect/timeout_ms", str(int(connect_timeout_s * 1000)))
        conf.insert_json5("connect/retry", CONNECT_RETRY)
    for path, value in (settings or {}).items():
        conf.insert_json5(path, json.dumps(value))
    return conf


def size_filters(limits: list[tuple[str, tuple[str, ...], int]]) -> list[dict]:
    """zenoh ``low_pass_filter`` rules for a hub: what comes in on a key above its size limit
    is dropped at the router (``Keys.size_limits``), so oversize garbage costs no process
    behind it anything."""
    return [{"id": f"size-{i}", "flows": ["ingress"], "messages": list(messages),
             "key_exprs": [key], "size_limit": limit}
            for i, (key, messages, limit) in enumerate(limits)]


# Payloads above this (no lockstep message comes near it) lose their sender's priority and
# congestion control at the hub: sent at the lowest data priority, dropped rather than waited
# for when a link is full. A stranger's BLOCKing 200 KB puts then cannot make the hub's one
# network thread wait on a busy link while the lockstep traffic queues behind them.
LARGE_PAYLOAD = 64 * 1024


def large_payload_qos(threshold: int = LARGE_PAYLOAD) -> list[dict]:
    """zenoh ``qos/network`` overwrite rules for a hub (see LARGE_PAYLOAD)."""
    return [{"id": "large-payloads", "flows": ["ingress"], "messages": ["put", "query"],
             "key_exprs": ["**"], "payload_size": f"{threshold + 1}..",
             "overwrite": {"priority": "data_low", "congestion_control": "drop"}}]


# What a hub sends out is only waited for on the links of the run's own lockstep peers.
# Sense, Act and world/tick are published with BLOCK, and a hub forwards a message with the
# congestion control it came with: a listener on antnav/** that reads slower than the run
# (or not at all) made the hub wait on its full queue, up to 5 s a message, and then close
# its link (measured: a live `antnav/**` subscriber took a 3-robot run from ~500 to 0-50
# ticks/s; docs/RELIABILITY.md, "A listener"). Dropped on a full queue instead: a robot's or
# the store's link holds at most one or two lockstep messages a tick (the next tick needs
# their answers first), so its queue never fills and nothing it needs is ever dropped; a
# listener that cannot keep up loses messages, not the run's time.
def listener_qos(lockstep_zids: list[str] | tuple[str, ...] = ()) -> list[dict]:
    """zenoh ``qos/network`` egress rules for a hub: every put and delete it sends out is
    dropped rather than waited for when that link's queue is full, except on the links of
    ``lockstep_zids`` (a recorder, which must get every message), where it is waited for."""
    kinds = ["put", "delete"]
    rules = [{"id": "listeners-drop", "flows": ["egress"], "messages": kinds,
              "key_exprs": ["**"], "overwrite": {"congestion_control": "drop"}}]
    if lockstep_zids:  # after the rule above: zenoh applies the rules in this order
        rules.append({"id": "lockstep-peers-block", "flows": ["egress"], "messages": kinds,
                      "key_exprs": ["**"], "zids": list(lockstep_zids),
                      "overwrite": {"congestion_control": "block"}})
    return rules


def new_zid() -> str:
    """A fresh zenoh id (32 hex digits), for a peer a hub must know before it connects.
    Its first digit is never 0: zenoh refuses ids with leading zeros (a uuid4's hex string
    starts with one in 1 run of 16)."""
    return f"{secrets.randbits(128) | 1 << 127:032x}"


def check_zid(text: str) -> str:
    """``text`` if it is a zenoh id (1 to 32 hex digits, no leading zero), else ValueError."""
    if not re.fullmatch(r"[1-9a-f][0-9a-f]{0,31}", text):
        raise ValueError(f"{text!r} is not a zenoh id (1 to 32 lowercase hex digits, "
                         "the first not 0)")
    return text


def open_session(mode: str = "client", listen: list[str] | None = None,
                 connect: list[str] | None = None, settings: dict[str, Any] | None = None,
                 connect_timeout_s: float = START_TIMEOUT_S) -> zenoh.Session:
    return zenoh.open(zenoh_config(mode, listen, connect, settings, connect_timeout_s))


# zenoh's runtimes (rx, tx, accept) handed over to its one "app" thread: a client process
# that sends and receives a few messages a tick then pays no wake-ups between zenoh threads
# (robot CPU per tick -10 to -15 %, docs/PERFORMANCE.md). Read by zenoh when it first starts
# a runtime; a ZENOH_RUNTIME already in the environment wins.
RUNTIME_ENV = "ZENOH_RUNTIME"
ONE_THREAD_RUNTIME = "(rx: (handover: app), tx: (handover: app), acc: (handover: app))"


def use_one_zenoh_thread() -> None:
    """Run this process's zenoh on one thread (call before the first session opens).

    Not for a hub (a process other clients connect to): zenoh closes a TCP link with a 10 s
    SO_LINGER, so closing the link of a peer that stopped reading blocks the closing thread
    for up to 10 s; on one thread that is every link of the hub (docs/RELIABILITY.md)."""
    os.environ.setdefault(RUNTIME_ENV, ONE_THREAD_RUNTIME)


PARENT_ENV = "ANTNAV_PARENT_PID"


def exit_with_parent(stop: Callable[[], object], interval_s: float = 0.5,
                     grace_s: float = 10.0) -> None:
    """When started by a launcher (``ANTNAV_PARENT_PID`` set), call ``stop`` once that
    launcher is gone, so a killed launcher leaves no orphaned processes behind; a process
    still there ``grace_s`` later (say, blocked connecting to a hub that died) exits hard."""
    parent = os.environ.get(PARENT_ENV)
    if not parent:
        return

    def watch() -> None:
        while os.getppid() == int(parent):
            time.sleep(interval_s)
        log.warning("launcher %s is gone; stopping", parent)
        stop()
        time.sleep(grace_s)
        log.error("still running %.0f s after the launcher died; exiting", grace_s)
        os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an address or ``localhost``) reaches this host only."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False  # a host name: it may well resolve to a public address


ASK_AGAIN_S = 0.05


def ask_world(session: zenoh.Session, key: str, timeout_s: float,
              valid: Callable[[dict], bool] = lambda _: True) -> dict:
    """The first valid map the world answers on ``key``, asking again until ``timeout_s``
    passes (a world still starting has no queryable yet); TimeoutError then."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for reply in session.get(key, timeout=1.0):
            if reply.ok is None:
                continue
            try:
                answer = decode_map(reply.ok.payload.to_bytes())
            except ProtocolError as exc:
                log.warning("bad reply on %s: %s", key, exc)
                continue
            if valid(answer):
                return answer
            log.warning("bad reply on %s: %r", key, answer)
        # A world still starting answers nothing at once: asking 20 times a second costs
        # nothing and loses at most 50 ms of every start.
        time.sleep(ASK_AGAIN_S)
    raise TimeoutError(f"no world answered on {key} within {timeout_s:.0f} s")


def fetch_world_info(session: zenoh.Session, keys: Keys, timeout_s: float) -> dict:
    """Ask the world who we are talking to (world/info)."""
    return ask_world(session, keys.world_info, timeout_s)


def world_name(info: dict) -> str:
    """A world, as its world/info names it: run id, scenario, seed, length."""
    run, scenario = info.get("run"), info.get("scenario")
    name = scenario.get("name", "?") if isinstance(scenario, dict) else "?"
    return (f"run {run if isinstance(run, str) else '?'} (scenario {name}, "
            f"seed {info.get('seed', '?')}, {info.get('ticks', '?')} ticks)")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Rejections:
    """Counts rejected input by where it arrived and why; logs each ``where`` at most once per
    interval (with the latest reason and the running count), so garbage cannot flood the log."""

    def __init__(self, logger: logging.Logger, interval_s: float = 5.0) -> None:
        self.counts: Counter[str] = Counter()
        self._logger = logger
        self._interval = interval_s
        self._last_logged: dict[str, float] = {}

    def reject(self, where: str, reason: object) -> None:
        self.counts[where] += 1
        now = time.monotonic()
        if now - self._last_logged.get(where, -1e9) >= self._interval:
            self._last_logged[where] = now
            self._logger.warning("rejected on %s: %s (%d so far)", where, reason,
                                 self.counts[where])

    @property
    def total(self) -> int:
        return sum(self.counts.values())
