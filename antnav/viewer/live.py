"""The viewer's Zenoh side: a client of the world that only listens (and asks a few queries).

One thread owns the session. Zenoh callbacks only put what arrives into a queue
(docs/ZENOH.md: never block in a callback); the thread decodes it into the
:class:`~antnav.viewer.model.ViewModel` (under the model's lock), writes it to the
recording if there is one, polls the pheromone field a few times a second and
publishes the page's pause/resume commands. The world never waits for any of it:
publications to a slow viewer are dropped by Zenoh, not held.
"""

from __future__ import annotations

import logging
import queue
import threading
import time

import msgpack
import zenoh

from antnav.base.protocol import Keys, decode_map, encode_control
from antnav.base.transport import Rejections, zenoh_config

from .config import ViewerConfig
from .model import ViewModel
from .recorder import Recorder

log = logging.getLogger(__name__)

# How often a viewer asks for the final field when a run finishes, before it gives up (each
# ask waits at most query_timeout_s).
FINAL_FIELD_TRIES = 3


def _unpack(payload: bytes) -> dict:
    obj = msgpack.unpackb(payload, raw=False, strict_map_key=False)
    if not isinstance(obj, dict):
        raise ValueError(f"payload is a {type(obj).__name__}, not a map")
    return obj


class LiveSource:
    def __init__(self, endpoint: str, model: ViewModel, lock: threading.Lock,
                 keys: Keys = Keys(), config: ViewerConfig = ViewerConfig(),
                 recorder: Recorder | None = None, exit_on_finish: bool = False,
                 settings: dict | None = None) -> None:
        self.endpoint = endpoint
        self.settings = settings  # credentials for a secured world (antnav.base.security)
        self.model = model
        self.lock = lock
        self.keys = keys
        self.config = config
        self.recorder = recorder
        self.exit_on_finish = exit_on_finish
        self.stop_event = threading.Event()
        self.done = threading.Event()  # set when the thread has closed everything
        self.rejections = Rejections(log)
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()
        self._commands: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name="zenoh", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self.stop_event.set()

    def command(self, command: str, value: float | None = None) -> None:
        """A page's command (``pause``, ``resume``), sent from the Zenoh thread."""
        if command in ("pause", "resume"):
            self._commands.put(command)

    # -- the thread ---------------------------------------------------------------

    def _run(self) -> None:
        try:
            while not self.stop_event.is_set():
                session = self._open()
                if session is None:
                    continue
                with session:
                    self._serve(session)
                    break
        except Exception:  # a bug here must still close the recording and say so
            log.exception("viewer thread failed")
        finally:
            if self.recorder is not None:
                self.recorder.close()
                log.info("recording closed: %s (%d messages)", self.recorder.path,
                         sum(self.recorder.counts.values()))
            self.done.set()

    def _open(self) -> zenoh.Session | None:
        conf = zenoh_config("client", connect=[self.endpoint], settings=self.settings,
                            connect_timeout_s=self.config.connect_timeout_s)
        try:
            session = zenoh.open(conf)
        except zenoh.ZError as exc:
            log.info("world not reachable at %s: %s", self.endpoint, exc)
            with self.lock:
                self.model.on_connected(False)
            self.stop_event.wait(0.5)
            return None
        with self.lock:
            self.model.on_connected(True)
        return session

    def _serve(self, session: zenoh.Session) -> None:
        k, put = self.keys, self._inbox.put
        # Recording: every publication of the run; viewing only: what the page draws.
        keys = [k.everything] if self.recorder is not None else [
            k.world_scene, k.world_status, k.pheromone_deposits]
        entities = [session.declare_subscriber(
            key, lambda s: put(("pub", str(s.key_expr), s.payload.to_bytes()))) for key in keys]
        entities.append(session.liveliness().declare_subscriber(
            f"{k.root}/alive/**", history=True,
            handler=lambda s: put(("alive", str(s.key_expr), s.kind == zenoh.SampleKind.PUT))))
        token = None
        try:
            self._ask(session, k.world_info)
            self._ask(session, k.world_scene)
            if self.recorder is not None:
                token = session.liveliness().declare_token(k.recorder_alive)
            self._loop(session)
        finally:
            if token is not None:
                token.undeclare()
            for e in entities:
                e.undeclare()

    def _loop(self, session: zenoh.Session) -> None:
        period = 1.0 / self.config.field_hz
        next_field = time.monotonic()
        finished_at: float | None = None
        world_was_alive = True  # _serve asked the world's info just before
        last_state = ""
        while not self.stop_event.is_set():
            self._drain(timeout=0.05)
            with self.lock:
                model = self.model
                alive, state = model.world_alive, model.state
                store = model.store_alive
            if alive and not world_was_alive:  # a world came back (maybe another run)
                self._ask(session, self.keys.world_info)
                self._ask(session, self.keys.world_scene)
            world_was_alive = alive
            while not self._commands.empty():
                session.put(self.keys.world_control, encode_control(self._commands.get()))
            now = time.monotonic()
            if state != last_state:  # paused, resumed, started: show the field as it is now
                next_field, last_state = now, state
            if store and now >= next_field and state in ("running", "paused", "waiting"):
                self._ask(session, self.keys.pheromone_field)
                next_field = now + (period if state == "running" else 2.0)
            if state == "finished" and finished_at is None:
                # The final field, before the store is stopped: asked even when the store's
                # presence was not seen (a busy machine can hide it), a few times if need be,
                # since a recording must end on the field the world wrote.
                for _ in range(FINAL_FIELD_TRIES):
                    if self._ask(session, self.keys.pheromone_field):
                        break
                finished_at = time.monotonic()
            if finished_at is not None and self.exit_on_finish \
                    and now - finished_at >= self.config.finish_grace_s:
                self._drain(timeout=0.0)
                log.info("run finished; viewer exits")
                return

    def _drain(self, timeout: float) -> None:
        """Apply what arrived (all of it, waiting at most ``timeout`` for the first)."""
        try:
            item = self._inbox.get(timeout=timeout) if timeout > 0 else self._inbox.get_nowait()
        except queue.Empty:
            return
        batch = [item]
        while len(batch) < 10_000:
            try:
                batch.append(self._inbox.get_nowait())
            except queue.Empty:
                break
        with self.lock:
            for kind, key, payload in batch:
                self._apply(kind, key, payload)

    def _apply(self, kind: str, key: str, payload) -> None:
        at = time.time_ns()
        if kind == "alive":
            self.model.on_liveliness(key, payload)
            if self.recorder is not None:
                self.recorder.liveliness(key, payload, at)
            return
        try:
            message = _unpack(payload)
        except Exception as exc:  # msgpack raises several unrelated types
            self.rejections.reject(key, exc)
            return
        self.model.ingest(key, message)
        if self.recorder is not None:
            try:
                self.recorder.record(key, message, at)
            except (ValueError, TypeError) as exc:
                self.rejections.reject(f"recording {key}", exc)

    def _ask(self, session: zenoh.Session, key: str) -> bool:
        """One query (info, scene or field); its reply is taken as if published on ``key``.
        True when a valid reply came."""
        try:
            replies = session.get(key, timeout=self.config.query_timeout_s)
            for reply in replies:
                if reply.ok is None:
                    continue
                raw = reply.ok.payload.to_bytes()
                try:
                    decode_map(raw)
                except ValueError as exc:
                    self.rejections.reject(key, exc)
                    continue
                self._inbox.put(("pub", key, raw))
                return True
        except zenoh.ZError as exc:
            self.rejections.reject(key, exc)
        return False

