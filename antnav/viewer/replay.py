"""Play an MCAP recording back into the same page, at a chosen speed, with pause and restart.

The replay starts when a page first asks for the state (nothing is played to nobody), or stays
paused until the page's Resume with ``start_paused``."""

from __future__ import annotations

import base64
import json
import logging
import threading
import time
from pathlib import Path

from mcap.reader import make_reader

from antnav.base.protocol import Keys

from .model import FIELD_BYTES, ViewModel
from .schemas import FOXGLOVE_GRID_TOPIC, FOXGLOVE_SCENE_TOPIC

log = logging.getLogger(__name__)

SPEEDS = (0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 50.0)


class RecordingError(ValueError):
    """A file that is not an antnav recording; the message says why."""


def read_messages(path: Path) -> list[tuple[str, int, dict]]:
    """(topic, log time in ns, message) of every antnav channel, in log-time order."""
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            out = []
            for _schema, channel, message in reader.iter_messages(log_time_order=True):
                if channel.topic in (FOXGLOVE_SCENE_TOPIC, FOXGLOVE_GRID_TOPIC):
                    continue
                out.append((channel.topic, message.log_time, json.loads(message.data)))
    except OSError as exc:
        raise RecordingError(f"{path}: {exc.strerror or exc}") from exc
    except Exception as exc:  # mcap raises its own and struct errors on a damaged file
        raise RecordingError(f"{path}: not a readable MCAP recording "
                             f"({exc.__class__.__name__}: {exc})") from exc
    return out


class ReplaySource:
    """Feeds a recording's messages to the model, paced by their log times / speed."""

    def __init__(self, path: Path, model: ViewModel, lock: threading.Lock,
                 keys: Keys = Keys(), speed: float = 1.0, start_paused: bool = False) -> None:
        self.messages = read_messages(path)
        self.model = model
        self.lock = lock
        self.keys = keys
        self.speed = speed
        self.paused = start_paused
        self.watched = False  # a page has asked for the state: the replay may run
        self._restart = False
        self.stop_event = threading.Event()
        self.done = threading.Event()
        self._wake = threading.Event()
        self._thread = threading.Thread(target=self._run, name="replay", daemon=True)
        t0 = self.messages[0][1] if self.messages else 0
        self._t0 = t0
        self.duration_s = (self.messages[-1][1] - t0) / 1e9 if self.messages else 0.0
        with lock:
            model.connected = model.world_alive = True
            self._publish_state(0.0, 0)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self.stop_event.set()
        self._wake.set()

    def command(self, command: str, value: float | None = None) -> None:
        if command == "page":  # a page is watching (web.py): play from now on
            self.watched = True
        elif command == "restart":
            self._restart = True
        elif command == "pause":
            self.paused = True
        elif command == "resume":
            self.paused = False
        elif command == "speed" and value is not None and 0 < value <= 1000:
            self.speed = float(value)
        self._wake.set()

    def _publish_state(self, position_s: float, index: int) -> None:
        self.model.replay = {"speed": self.speed, "paused": self.paused,
                             "waiting": not self.watched,
                             "position_s": round(position_s, 3),
                             "duration_s": round(self.duration_s, 3),
                             "messages": index, "total": len(self.messages),
                             "done": index >= len(self.messages)}

    def _run(self) -> None:
        try:
            self._play()
        finally:
            self.done.set()

    def _play(self) -> None:
        """Until stopped: the messages in log-time order, paced by speed; at the end it waits
        (for a restart, or the stop)."""
        position = 0.0  # seconds of recording played
        index = 0
        last = time.monotonic()
        while not self.stop_event.is_set():
            now = time.monotonic()
            if self._restart:
                self._restart, position, index = False, 0.0, 0
                with self.lock:
                    self.model.reset()
                    self.model.connected = self.model.world_alive = True
            elif not self.paused and self.watched and index < len(self.messages):
                position += (now - last) * self.speed
            last = now
            with self.lock:
                while index < len(self.messages) and \
                        (self.messages[index][1] - self._t0) / 1e9 <= position:
                    topic, _, message = self.messages[index]
                    self._feed(topic, message)
                    index += 1
                if index >= len(self.messages):
                    position = self.duration_s
                self._publish_state(position, index)
            self._wake.wait(0.02 if index < len(self.messages) else 0.2)
            self._wake.clear()
        log.info("replay stopped after %d messages", index)

    def _feed(self, topic: str, message: dict) -> None:
        if topic.startswith(self.keys.root + "/alive/"):
            self.model.on_liveliness(message.get("key", topic), bool(message.get("present")))
            if topic == self.keys.world_alive:
                self.model.world_alive = True  # a replay stays "reachable": it is the file
            return
        if topic == self.keys.pheromone_field:
            message = dict(message)
            for name in FIELD_BYTES:
                if isinstance(message.get(name), str):
                    message[name] = base64.b64decode(message[name])
        self.model.ingest(topic, message)


def recorded_root(path: Path) -> str:
    """The key root (``antnav/v1[/namespace]``) the recording was made under."""
    try:
        with open(path, "rb") as f:
            for record in make_reader(f).iter_metadata():
                if record.name == "antnav":
                    return record.metadata.get("root", "antnav/v1")
    except OSError as exc:
        raise RecordingError(f"{path}: {exc.strerror or exc}") from exc
    except Exception as exc:
        raise RecordingError(f"{path}: not a readable MCAP recording "
                             f"({exc.__class__.__name__}: {exc})") from exc
    raise RecordingError(f"{path}: no antnav metadata: not an antnav recording")
