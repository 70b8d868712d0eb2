"""What a passive listener costs a lockstep run: ticks per second with and without one
(tools/listener_probe.py prints it).

Starts one distributed run (3 robots, fig6b, lockstep, far more ticks than it will play),
then, in turn and ``--rounds`` times over, attaches each listener for ``--window`` seconds and
measures the run's pace from the world's status messages (one every 100 ticks), so every
kind of listener is measured interleaved with the others on the same machine state. A
listener is a separate plain zenoh client (zenoh's defaults, as a stranger's would be) that
only declares a subscriber:

- ``none``: no listener (the reference);
- ``live:KEY``: a callback that counts;
- ``slow:KEY``: a callback that sleeps 1 ms a message (slower than the run sends);
- ``frozen:KEY``: SIGSTOPped once subscribed; the hub closes its link when its 10 s lease
  ends, with the link full (use ``--window 25``; ``--frozen-lease-ms 1000`` ends it sooner).

:func:`summarize` gives, per listener, the ticks per second (median over rounds and its
range), the ratio to ``none`` and the longest gap between two status messages (a stall).
"""

from __future__ import annotations

import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path

import zenoh

from antnav.base.protocol import Keys, decode_map
from antnav.base.transport import free_port, open_session

from .launched import launch

KINDS = ("none", "live", "slow", "frozen")
DEFAULT_LISTENERS = ("none", "live:antnav/**", "none", "slow:antnav/**", "frozen:antnav/**")
SLOW_S = 0.001  # what a slow listener's callback sleeps per message
FROZEN_LEASE_ENV = "LISTENER_PROBE_FROZEN_LEASE_MS"  # a frozen listener's lease, if not 10 s


def parse_listener(text: str) -> tuple[str, str]:
    """``none`` or ``KIND:KEY`` as (kind, key); ValueError names what is wrong."""
    if text == "none":
        return "none", ""
    kind, _, key = text.partition(":")
    if kind not in KINDS[1:] or not key:
        raise ValueError(f"{text!r}: a listener is none or live|slow|frozen:KEY")
    return kind, key


class TickWatch:
    """The world's ticks as its status messages report them, with when each arrived."""

    def __init__(self, endpoint: str, keys: Keys = Keys()) -> None:
        self.samples: list[tuple[float, int]] = []
        self._lock = threading.Lock()
        self._session = open_session("client", connect=[endpoint])
        self._sub = self._session.declare_subscriber(keys.world_status, self._on_status)

    def _on_status(self, sample) -> None:
        try:
            tick = decode_map(sample.payload.to_bytes())["tick"]
        except Exception:  # noqa: BLE001 - a probe: ignore what is not a status
            return
        with self._lock:
            self.samples.append((time.monotonic(), tick))

    @property
    def tick(self) -> int:
        with self._lock:
            return self.samples[-1][1] if self.samples else -1

    def window(self, start: float, end: float) -> dict:
        """Ticks per second and the longest gap between status messages in [start, end]."""
        with self._lock:
            inside = [(t, k) for t, k in self.samples if start <= t <= end]
        if len(inside) < 2:
            return {"ticks_per_s": 0.0, "longest_gap_s": round(end - start, 2)}
        times = [start] + [t for t, _ in inside] + [end]
        gap = max(b - a for a, b in zip(times, times[1:]))
        rate = (inside[-1][1] - inside[0][1]) / (inside[-1][0] - inside[0][0])
        return {"ticks_per_s": round(rate, 1), "longest_gap_s": round(gap, 2)}

    def close(self) -> None:
        self._sub.undeclare()
        self._session.close()


def start_listener(endpoint: str, kind: str, key: str) -> subprocess.Popen:
    """A separate process that subscribes to ``key`` (see the module's docstring)."""
    return subprocess.Popen([sys.executable, "-m", "antnav.reliability.listeners", kind, key,
                             endpoint],
                            stdin=subprocess.DEVNULL)


def attach(endpoint: str, kind: str, key: str, settle_s: float = 1.0) -> subprocess.Popen:
    """Start a listener and give it ``settle_s`` to subscribe (then freeze it if frozen)."""
    proc = start_listener(endpoint, kind, key)
    time.sleep(settle_s)
    if kind == "frozen":
        os.kill(proc.pid, signal.SIGSTOP)
    return proc


def detach(proc: subprocess.Popen) -> None:
    os.kill(proc.pid, signal.SIGCONT)
    proc.kill()
    proc.wait()


def listen(kind: str, key: str, endpoint: str) -> None:
    """Be a listener of ``kind`` on ``key`` until killed (what :func:`start_listener` runs)."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    if kind == "frozen" and os.environ.get(FROZEN_LEASE_ENV):
        conf.insert_json5("transport/link/tx/lease", os.environ[FROZEN_LEASE_ENV])
    count = [0]

    def on_sample(_sample) -> None:
        count[0] += 1
        if kind == "slow":
            time.sleep(SLOW_S)

    with zenoh.open(conf) as session:
        session.declare_subscriber(key, on_sample)
        while True:
            time.sleep(1)


def launch_run(port: int, out: Path, robots: int, scenario: str, seed: int,
               extra: list[str]) -> subprocess.Popen:
    """A distributed run far longer than any probe, on ``port`` (its stderr a pipe)."""
    return launch(["--robots", str(robots), "--ticks", "10000000", "--scenario", scenario,
                   "--seed", str(seed), "--port", str(port), "--out", str(out), *extra],
                  subprocess.PIPE)


def stop_run(launch: subprocess.Popen, timeout: float = 60.0) -> str:
    """Ask the launcher to stop (SIGINT) and return what it wrote on stderr."""
    launch.send_signal(signal.SIGINT)
    try:
        _, err = launch.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        launch.kill()
        _, err = launch.communicate()
    return err


def probe(listeners: list[str], window_s: float, rounds: int, robots: int = 3,
          scenario: str = "fig6b", seed: int = 1, extra: Sequence[str] = (),
          out: Path | None = None) -> list[dict]:
    """Measure every listener ``rounds`` times, interleaved; one row per measurement."""
    parsed = [(text, *parse_listener(text)) for text in listeners]
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    out = Path(out or tempfile.mkdtemp(prefix="listener-probe-"))
    launch = launch_run(port, out, robots, scenario, seed, list(extra))
    rows: list[dict] = []
    watch = None
    try:
        watch = TickWatch(endpoint)
        deadline = time.monotonic() + 120
        while watch.tick < 200:
            if launch.poll() is not None or time.monotonic() > deadline:
                assert launch.stderr is not None  # launch_run gives it a pipe
                raise RuntimeError(f"the run did not start: {launch.stderr.read()[-2000:]}")
            time.sleep(0.1)
        for round_ in range(rounds):
            for text, kind, key in parsed:
                proc = attach(endpoint, kind, key) if kind != "none" else None
                start = time.monotonic()
                time.sleep(window_s)
                row = {"round": round_, "listener": text, **watch.window(start, time.monotonic()),
                       "load": round(os.getloadavg()[0], 2)}
                if proc is not None:
                    detach(proc)
                rows.append(row)
                print(f"round {round_}  {text:24s} {row['ticks_per_s']:7.0f} ticks/s  "
                      f"longest gap {row['longest_gap_s']:5.2f} s  load {row['load']}",
                      flush=True)
                time.sleep(1.0)  # the hub forgets the listener before the next window
    finally:
        if watch is not None:
            watch.close()
        stop_run(launch)
    return rows


def summarize(rows: list[dict]) -> list[dict]:
    """Per listener: median ticks/s, its range, ratio to ``none``, longest gap."""
    by: dict[str, list[dict]] = {}
    for row in rows:
        by.setdefault(row["listener"], []).append(row)
    none = statistics.median(r["ticks_per_s"] for r in by.get("none", [])) if "none" in by \
        else None
    table = []
    for listener, group in by.items():
        rates = [r["ticks_per_s"] for r in group]
        median = statistics.median(rates)
        table.append({"listener": listener, "ticks_per_s": median,
                      "range": [min(rates), max(rates)],
                      "vs_none": round(median / none, 2) if none else None,
                      "longest_gap_s": max(r["longest_gap_s"] for r in group)})
    return table


if __name__ == "__main__":
    listen(*sys.argv[1:4])
