"""What a distributed run leaves in its folder (``--out``): events.csv and trails.csv as the
run goes, a checkpoint with a partial summary every ``checkpoint_every`` ticks, and at the
end the final field (the store's, or an empty one when pheromone is off) and summary.json;
and, when recording, the wait for the recorder to take the final field and leave.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from pathlib import Path

from antnav.base.protocol import ProtocolError, decode_map
from antnav.base.transport import Rejections

from . import checkpoint, results
from .checkpoint import CHECKPOINT_FILE, world_state
from .run_config import FieldShape
from .sim import World
from .wire import Link

log = logging.getLogger(__name__)

# chosen: how long a recording world stays up after the run for the recorder to fetch the
# final field and leave (it asks at most 3 times, 2 s each, then lingers 0.5 s).
RECORDER_GRACE_S = 10.0


class Outputs:
    def __init__(self, world: World, link: Link, rejections: Rejections, *, out: Path | None,
                 checkpoint_every: int, pheromone: bool, field: FieldShape) -> None:
        self.world = world
        self.link = link
        self.rejections = rejections
        self.out = out
        self.checkpoint_every = checkpoint_every
        self.pheromone = pheromone
        self.field = field  # the run's: an empty final field has its cells and sigma_max
        self.log: results.ResultsLog | None = None  # the logs, once the run has started

    def open(self, fresh: bool) -> None:
        """The run starts (``fresh``: a new run, which owns the folder's logs; otherwise a
        resumed one, which appends to the logs cut back to its checkpoint)."""
        if self.out is not None:
            self.log = results.ResultsLog(self.out, self.world, fresh=fresh)

    def checkpoint_due(self) -> bool:
        every = self.checkpoint_every
        return bool(every) and self.world.tick % every == 0 and self.log is not None

    def checkpoint(self, extra: dict, summary: dict) -> None:
        """Logs flushed, then the checkpoint (with ``extra`` beside the world's state), then a
        partial summary: a crash at any point leaves a checkpoint whose log rows are all on
        disk."""
        logs, out = self.log, self.out
        assert logs is not None and out is not None, "checkpoint() with no run folder open"
        logs.flush()
        checkpoint.save(out / CHECKPOINT_FILE, world_state(self.world, extra=extra))
        results.write_summary(out, summary)

    def finish(self, summary: dict, store_alive: bool) -> None:
        """The final field, the logs closed and summary.json, written last: the final one
        means all is whole."""
        out = self.out
        if out is None:
            return
        field = self._fetch_field() if self.pheromone or store_alive else None
        if field is None and not self.pheromone:
            field = self._empty_field()  # nothing was deposited: no store needed to say so
        if field is not None:
            results.write_field(out, field)
        self.world.sample_series()  # the last tick: each robot's last row holds its totals
        if self.log is not None:
            self.log.close()
            results.write_summary(out, summary)
        else:  # stopped before tick 0
            results.write_results(out, summary, self.world)

    def _empty_field(self) -> dict:
        cell, sigma = float(self.field.cell_size), int(self.field.sigma_max)
        w, h = self.world.scenario.width, self.world.scenario.height
        rows, cols = math.ceil(h / cell), math.ceil(w / cell)
        return {"cell": cell, "width": w, "height": h, "rows": rows, "cols": cols,
                "sigma_max": sigma, "kinds": bytes(rows * cols), "conc": bytes(rows * cols)}

    def _fetch_field(self) -> dict | None:
        """The store's final field; in lockstep every deposit is acknowledged by now."""
        for payload in self.link.fetch_field():
            if payload is not None:
                try:
                    return decode_map(payload)
                except ProtocolError as exc:
                    self.rejections.reject("pheromone/field reply", exc)
        log.warning("no pheromone field from the store; %s not written", results.FIELD_FILE)
        return None


def let_the_recorder_finish(recorder_alive: Callable[[], bool], take: Callable[[float], None],
                            now: Callable[[], float]) -> None:
    """Stay up until the recorder has taken the final field and left: the store (and the
    recorder) reach each other through this process, so a world that exits at once makes
    the recording end on an older field. ``take(timeout)`` handles one message."""
    deadline = now() + RECORDER_GRACE_S
    while recorder_alive() and now() < deadline:
        take(0.05)
    if recorder_alive():
        log.warning("the recorder was still there %.0f s after the run finished",
                    RECORDER_GRACE_S)
