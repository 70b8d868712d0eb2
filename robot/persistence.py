"""A robot's rule base and counters on disk, so a robot that comes back resumes what it learnt,
and the journal of the ticks it played since, so a robot restarted mid-run replays them and
goes on from the very tick it died in (docs/RELIABILITY.md).

The checkpoint (``robot-<id>.json``) is the brain's whole state between two ticks
(:meth:`Brain.state`) and names its journal (``robot-<id>.senses-<gen>``): one record per
tick played since, the Sense and the pheromone reading the brain decided on, written (an
unbuffered ``write``, so the kernel holds it) after the tick's deposits were acknowledged and
before its Act is sent. The brain is a function of its state and of what it senses, so the
checkpoint and its journal give back the brain as it was after the journal's last tick; the
deposits of those ticks are in the store already and their Acts with the world.
"""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path

import msgspec

from antnav.base.protocol import ProtocolError, Sense, SenseReading

from .brain import Brain

FORMAT = 1


class CheckpointError(ValueError):
    """A checkpoint file that cannot be used; the message names the file and the problem."""


class OtherRunCheckpoint(CheckpointError):
    """A sound checkpoint, learnt in another run than the world's: not to be resumed."""


def path_for(directory: Path, robot: int) -> Path:
    return directory / f"robot-{robot}.json"


def save(brain: Brain, path: Path, tick: int, run: str | None = None,
         journal: int | None = None, next_tick: int | None = None) -> None:
    """Written to a temporary file and renamed, so a crash never leaves half a checkpoint.
    ``run`` is the world's run id (world/info's ``run``), when it sent one; ``journal`` the
    generation of the journal that goes on from this state, whose first tick would be
    ``next_tick``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    doc = {"format": FORMAT, "robot": brain.robot, "tick": tick, "run": run,
           "brain": brain.state()}
    if journal is not None:
        doc |= {"journal": journal, "next_tick": next_tick}
    tmp.write_text(json.dumps(doc))
    os.replace(tmp, path)


def journal_path(checkpoint: Path, gen: int) -> Path:
    """The journal of generation ``gen`` beside ``checkpoint`` (robot-<id>.senses-<gen>)."""
    return checkpoint.with_name(f"{checkpoint.stem}.senses-{gen}")


_LENGTH = struct.Struct("<I")


class Journal:
    """The ticks a robot played since its checkpoint, appended one record a tick."""

    def __init__(self, path: Path, fresh: bool) -> None:
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        flags = os.O_WRONLY | os.O_CREAT | os.O_APPEND | (os.O_TRUNC if fresh else 0)
        self._fd = os.open(path, flags, 0o644)

    def append(self, sense: bytes, reading: tuple[str, int] | None) -> None:
        record = msgspec.msgpack.encode([sense, reading])
        os.write(self._fd, _LENGTH.pack(len(record)) + record)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def read_journal(path: Path) -> list[tuple[Sense, SenseReading | None]]:
    """The journal's records in order; a record torn by a kill (the tick whose Act was never
    sent) is cut off the file. A missing file is an empty journal."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return []
    except OSError as exc:
        raise CheckpointError(f"journal {path}: cannot be read: {exc}") from exc
    records, at = [], 0
    while at + _LENGTH.size <= len(data):
        (size,) = _LENGTH.unpack_from(data, at)
        end = at + _LENGTH.size + size
        if end > len(data):
            break
        try:
            sense_bytes, reading = msgspec.msgpack.decode(data[at + _LENGTH.size:end])
            sense = Sense.from_wire(sense_bytes)
            read = None if reading is None else SenseReading(kind=reading[0],
                                                             concentration=reading[1])
        except (msgspec.DecodeError, ProtocolError, TypeError, ValueError) as exc:
            raise CheckpointError(f"journal {path}: bad record at byte {at}: {exc}") from exc
        records.append((sense, read))
        at = end
    if at < len(data):
        os.truncate(path, at)
    return records


def load(brain: Brain, path: Path, run: str | None = None) -> dict:
    """Restore ``brain`` from ``path``; returns the checkpoint's header (robot, tick).

    Raises :class:`OtherRunCheckpoint`, leaving ``brain`` untouched, when both the checkpoint
    and the world name their run and the runs differ: a rule base learnt under another seed,
    scenario or start is not this run's. A world or checkpoint without a run id is taken at
    its word."""
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"checkpoint {path}: cannot be read: {exc}") from exc
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path}: not an antnav robot checkpoint "
                              f"(format {doc.get('format') if isinstance(doc, dict) else '?'})")
    if doc.get("robot") != brain.robot:
        raise CheckpointError(f"checkpoint {path}: belongs to robot {doc.get('robot')}, "
                              f"not {brain.robot}")
    saved_run = doc.get("run")
    if run is not None and saved_run is not None and saved_run != run:
        raise OtherRunCheckpoint(f"checkpoint {path}: learnt in run {saved_run}, "
                                 f"not in this world's run {run}")
    try:
        brain.load_state(doc["brain"])
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"checkpoint {path}: bad brain state: {exc}") from exc
    journal, next_tick = doc.get("journal"), doc.get("next_tick")
    if not (isinstance(journal, int) and isinstance(next_tick, int)):
        journal = next_tick = None  # an older checkpoint: its rule base, no journal
    return {"robot": doc["robot"], "tick": doc.get("tick"), "run": saved_run,
            "journal": journal, "next_tick": next_tick}
