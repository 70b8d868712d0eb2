"""How a run starts: who tick 0 waits for, and from where the world goes on.

A new run waits for its expected robots (and the store with pheromone on, the recorder
when recording) up to the start timeout, then puts the robots that are up into the world
in id order. A restarted world (``--resume``) goes on from its checkpoint: it waits up to
:data:`RESUME_GRACE_S` for the checkpoint's robots, restores the world, cuts both logs back
to the checkpoint's rows, and goes on without the robots that are not back.
"""

from __future__ import annotations

import logging
import math
import uuid
from collections.abc import Callable
from pathlib import Path

from . import checkpoint, results
from .checkpoint import CHECKPOINT_FILE, restore_world
from .presence import Presence
from .sim import World

log = logging.getLogger(__name__)

# chosen: how long a resumed world waits for the robots of its checkpoint before it goes
# on without the missing ones (they left, or died with it); a restart takes ~1-2 s.
RESUME_GRACE_S = 10.0


class Startup:
    def __init__(self, *, expected_robots: list[int], pheromone: bool, wait_recorder: bool,
                 out: Path | None, resume: bool, run_id: str | None, start_timeout_s: float,
                 now: Callable[[], float]) -> None:
        """Raises CheckpointError for a checkpoint that cannot be resumed (the caller says
        so), before anything is written."""
        self.pheromone = pheromone
        self.wait_recorder = wait_recorder
        self.out = out
        self.start_timeout_s = start_timeout_s
        self._now = now
        self.saved: dict | None = None  # the checkpoint a restarted world goes on from
        self.robots: set[int] = set(expected_robots)  # whom tick 0 waits for
        self.resumed_from: int | None = None  # the checkpoint's tick, once resumed
        self._deadline = math.inf
        if resume and out is not None:
            path = out / CHECKPOINT_FILE
            if path.exists():
                self.saved = checkpoint.load(path)
                try:
                    self.robots = {int(d["id"]) for d in self.saved["robots"]}
                except (KeyError, TypeError, ValueError) as exc:
                    raise checkpoint.CheckpointError(f"{path}: no robot list ({exc!r})") from None
            else:
                log.warning("no checkpoint in %s: starting from tick 0", out)
        # Names this run in world/info (``run``), so a robot's saved rule base is resumed only in
        # the run it was learnt in, never in a later run that reuses the robot's folder. A
        # world resumed from a checkpoint is the same run.
        saved_run = (self.saved or {}).get("run")
        self.run_id = (saved_run if isinstance(saved_run, str) and saved_run
                       else run_id or uuid.uuid4().hex)

    @property
    def resuming(self) -> bool:
        return self.saved is not None

    def open(self) -> None:
        self._deadline = self._now() + (RESUME_GRACE_S if self.resuming
                                        else self.start_timeout_s)

    def patience(self) -> float:
        if self.resuming:
            return 0.2
        return max(0.0, min(self._deadline - self._now(), 0.5))

    def due(self, presence: Presence) -> bool:
        """Time to start: everyone tick 0 needs is up (with pheromone on that includes the
        store: a read that finds no store would give a robot no reading, and the run would
        depend on start-up order; with a recording, the recorder), or a resumed world's
        grace is over. Raises TimeoutError when a new run's start timeout passes first."""
        if presence.ready(self.robots, self.pheromone, self.wait_recorder):
            return True
        if self._now() < self._deadline:
            return False
        if self.resuming:
            return True
        missing = presence.missing(self.robots, self.pheromone, self.wait_recorder)
        raise TimeoutError(f"{', '.join(missing)} did not come up within "
                           f"{self.start_timeout_s:.0f} s")

    def enter(self, world: World, presence: Presence, admit: Callable[[int], object]) -> None:
        """Put the world where tick 0 (or the checkpoint's tick) starts from; ``admit(rid)``
        puts a robot that is up into it."""
        if self.saved is None:
            # Bodies enter the physics in id order, whatever order the robots came up in:
            # pymunk's results depend on insertion order, and runs must not.
            for rid in sorted(presence.alive):
                admit(rid)
            log.info("all %d robots present, starting", len(self.robots))
            return
        out = self.out
        assert out is not None  # a checkpoint is loaded from the run's folder only
        state, path = self.saved, out / CHECKPOINT_FILE
        try:
            restore_world(world, state)
            results.ResultsLog.resume(out, world, int(state["events_logged"]),
                                      int(state["trails_logged"]),
                                      int(state.get("series_logged", 0)))
            presence.reserve(int(r) for r in state.get("reserved", []))
        except (KeyError, TypeError, ValueError, OSError) as exc:
            raise checkpoint.CheckpointError(f"{path}: {exc}") from None
        for rid in sorted(self.robots - presence.alive):
            world.remove_robot(rid)
            log.warning("robot %d of the checkpoint is not back; going on without it", rid)
        presence.join_later(presence.alive - self.robots)
        self.resumed_from = world.tick
        log.warning("resumed from the checkpoint of tick %d with robots %s", world.tick,
                    sorted(world.robots))
