"""Durability of the pheromone field: a snapshot plus an append-only log of what changed it.

The store writes each accepted deposit batch and each commit (a reading that moved the
horizon) to the log *before* it replies, so whatever a robot saw acknowledged is on disk
when the store is killed. A restarted store loads the snapshot and replays the log: the
field, its pending batches and its record of which ``(robot, seq)`` it has seen come back
exactly, so a robot's resent batch is recognised as a duplicate and not applied twice.

Files in the state folder::

    field-snapshot.msgpack   {"v", "meta", "gen", "state"}: the field after every record of
                             the logs before ``gen``; replaced atomically (rename)
    field-log-<gen>.msgpack  records since that snapshot, one msgpack array each:
                             ["d", tick, robot, seq, kind code, int64 cell indices]
                             ["h", tick]  (a reading for ``tick`` committed what was before it)

A record torn by a kill in the middle of its write was never acknowledged: it is cut off
on load. The log is written with ``write`` on an unbuffered file, which survives the death
of the process (the kernel holds the data); ``fsync=True`` also survives the machine's.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import msgpack
import numpy as np

from .field import PheromoneField

log = logging.getLogger(__name__)

JOURNAL_VERSION = 1
SNAPSHOT_FILE = "field-snapshot.msgpack"


class JournalError(Exception):
    """A state folder that cannot be loaded; the message names the file and the problem."""


@dataclass(frozen=True)
class JournalConfig:
    # chosen: a snapshot every 20,000 records (about 10,000 ticks of 5 robots) keeps a
    # restart's replay under a second while a snapshot (~0.5 MB for fig4) stays rare.
    snapshot_every: int = 20_000
    # chosen: off. A killed store loses nothing without it; fsync per deposit (~1 ms on
    # this machine's disk) only buys survival of a power cut.
    fsync: bool = False


def _meta(field: PheromoneField) -> dict:
    """What a saved state must match to be loaded into ``field``."""
    return {"width": field.width, "height": field.height, "rows": field.rows,
            "cols": field.cols, **field.config.to_dict()}


class FieldJournal:
    """The state folder of one store. :meth:`load` first, then ``record_*`` as the field
    changes; :meth:`close` writes a final snapshot."""

    def __init__(self, folder: Path, field: PheromoneField,
                 config: JournalConfig = JournalConfig()) -> None:
        self.folder = Path(folder)
        self.field = field
        self.config = config
        self.gen = 0
        self.records = 0  # since the last snapshot
        self.replayed = 0
        self.torn_bytes = 0
        self._log: BinaryIO | None = None  # open from load() or snapshot() to close()

    # -- loading ------------------------------------------------------------

    def load(self) -> bool:
        """Bring the field back from the folder; False when there was nothing to load.
        Raises JournalError naming the file when a file is unreadable or does not fit."""
        self.folder.mkdir(parents=True, exist_ok=True)
        snap = self.folder / SNAPSHOT_FILE
        resumed = snap.exists()
        if resumed:
            self._load_snapshot(snap)
            self._replay(self._log_path(self.gen))
        else:
            self._write_snapshot()  # the folder now says which field it belongs to
        self._open_log()
        return resumed

    def _load_snapshot(self, path: Path) -> None:
        try:
            doc = msgpack.unpackb(path.read_bytes(), raw=False)
        except (OSError, ValueError, msgpack.UnpackException) as exc:
            raise JournalError(f"{path}: not a readable snapshot ({exc})") from None
        if not isinstance(doc, dict) or doc.get("v") != JOURNAL_VERSION:
            raise JournalError(f"{path}: not a version-{JOURNAL_VERSION} field snapshot")
        if doc.get("meta") != _meta(self.field):
            raise JournalError(f"{path}: saved for another field ({doc.get('meta')}), "
                               f"this store has {_meta(self.field)}")
        try:
            self.field.restore(doc["state"])
            self.gen = int(doc["gen"])
        except (KeyError, TypeError, ValueError) as exc:
            raise JournalError(f"{path}: {exc}") from None

    def _replay(self, path: Path) -> None:
        if not path.exists():
            return
        data = path.read_bytes()
        unpacker = msgpack.Unpacker(raw=False)
        unpacker.feed(data)
        good = 0  # bytes of whole records
        f = self.field
        try:
            for record in unpacker:
                if record[0] == "d":
                    _, tick, robot, seq, code, raw = record
                    idx = np.frombuffer(raw, dtype=np.int64).astype(np.intp)
                    f.deposit_cells(int(tick), int(robot), int(seq), int(code), idx)
                elif record[0] == "h":
                    f.advance_to(int(record[1]))
                else:
                    raise ValueError(f"unknown record {record[0]!r}")
                self.replayed += 1
                good = unpacker.tell()
        except (ValueError, TypeError, IndexError, msgpack.UnpackException) as exc:
            raise JournalError(f"{path}: record {self.replayed + 1} is corrupt ({exc})") from None
        self.torn_bytes = len(data) - good
        if self.torn_bytes:  # the tail of a write the kill interrupted: never acknowledged
            log.warning("%s: cutting off %d bytes of a torn last record", path, self.torn_bytes)
            with open(path, "r+b") as fh:
                fh.truncate(good)
        self.records = self.replayed

    # -- recording ----------------------------------------------------------

    def record_deposit(self, tick: int, robot: int, seq: int, code: int,
                       cells: np.ndarray) -> None:
        self._append(["d", tick, robot, seq, code,
                      np.asarray(cells, dtype=np.int64).tobytes()])

    def record_commit(self, tick: int) -> None:
        self._append(["h", tick])

    def _append(self, record: list) -> None:
        assert self._log is not None, "a record before load() or after close()"
        self._log.write(msgpack.packb(record))
        if self.config.fsync:
            os.fsync(self._log.fileno())
        self.records += 1
        if self.records >= self.config.snapshot_every:
            self.snapshot()

    def snapshot(self) -> None:
        """Save the whole field and start an empty log (the old one is then redundant)."""
        self.gen += 1
        self._write_snapshot()
        old = self._log_path(self.gen - 1)
        if self._log is not None:
            self._log.close()
        self._open_log()
        old.unlink(missing_ok=True)
        self.records = 0

    def close(self) -> None:
        if self._log is not None:
            self.snapshot()
            self._log.close()
            self._log = None

    # -- files --------------------------------------------------------------

    def _log_path(self, gen: int) -> Path:
        return self.folder / f"field-log-{gen}.msgpack"

    def _open_log(self) -> None:
        self._log = open(self._log_path(self.gen), "ab", buffering=0)

    def _write_snapshot(self) -> None:
        doc = {"v": JOURNAL_VERSION, "meta": _meta(self.field), "gen": self.gen,
               "state": self.field.state()}
        tmp = self.folder / (SNAPSHOT_FILE + ".tmp")
        with open(tmp, "wb") as fh:
            fh.write(msgpack.packb(doc))
            fh.flush()
            os.fsync(fh.fileno())
        tmp.replace(self.folder / SNAPSHOT_FILE)
