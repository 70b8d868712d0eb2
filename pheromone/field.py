"""The pheromone field: a pure, deterministic grid of pheromone types and concentrations.

No Zenoh here: the store process (``pheromone.store``) is a thin shell around this
class, and an in-process runner or a benchmark can use it directly.

Rules (paper, section 3.2): each cell has a type (none, attractive, repulsive) and an
integer concentration. A deposit of the cell's own type adds 1, up to sigma_max; a
repulsive deposit on an attractive cell replaces it (repulsive, concentration 1);
an attractive deposit on a repulsive cell changes nothing; a deposit on an empty
cell sets its type with concentration 1. One deposit batch is one marking action:
every distinct cell under its points receives exactly one deposit.

Lockstep semantics: robots act in ticks, and their messages reach the store in
whatever order the network delivers them. So that a run does not depend on that
order, a batch is only *recorded* when it arrives; it is *applied* (committed) when
the first reading for a later tick arrives, together with every other batch of an
earlier tick, sorted by ``(tick, robot, seq)``. A reading for tick ``t`` therefore
sees exactly the deposits made before tick ``t``, whatever the arrival order.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Iterable, Sequence

import numpy as np

from antnav.base.protocol import ATTRACTIVE, NONE, REPULSIVE, Kind
from antnav.base.settings.field_config import FieldConfig

KIND_NONE, KIND_ATTRACTIVE, KIND_REPULSIVE = 0, 1, 2
# Code (the uint8 stored in ``kinds``) -> the protocol's string, and back.
KIND_NAMES: tuple[Kind, Kind, Kind] = (NONE, ATTRACTIVE, REPULSIVE)
KIND_CODES: dict[str, int] = {NONE: KIND_NONE, ATTRACTIVE: KIND_ATTRACTIVE,
                              REPULSIVE: KIND_REPULSIVE}

# How many out-of-order sequence numbers are remembered per robot above its contiguous
# prefix. Beyond that, the oldest gap is forgotten (treated as received), which bounds
# memory when a robot skips numbers; a batch that late would be a bug anyway.
DEDUP_WINDOW = 4096


def kind_code(kind: str | int) -> int:
    """The uint8 code of a kind given as the protocol's string or as a code."""
    if isinstance(kind, str):
        try:
            return KIND_CODES[kind]
        except KeyError:
            raise ValueError(f"unknown pheromone kind {kind!r}") from None
    code = int(kind)
    if code not in (KIND_NONE, KIND_ATTRACTIVE, KIND_REPULSIVE):
        raise ValueError(f"unknown pheromone kind code {kind!r}")
    return code


class _SeenSeqs:
    """The sequence numbers received from one robot: a contiguous prefix plus a set above it.

    Robots number their batches from 0 and normally send them in order, so the set
    stays empty and memory is O(1) per robot.
    """

    __slots__ = ("low", "above")

    def __init__(self) -> None:
        self.low = 0  # every seq < low has been received
        self.above: set[int] = set()

    def add(self, seq: int) -> bool:
        """Record ``seq``; False when it was already received (a duplicate)."""
        if seq < self.low or seq in self.above:
            return False
        if seq == self.low:
            self._advance(seq + 1)
        else:
            self.above.add(seq)
            if len(self.above) > DEDUP_WINDOW:
                self._advance(min(self.above))
        return True

    def _advance(self, low: int) -> None:
        above = self.above
        # Every entry of ``above`` is >= low, so only the contiguous run needs moving.
        while low in above:
            above.remove(low)
            low += 1
        self.low = low


class PheromoneField:
    """A grid of ``cell_size`` cells over a ``width`` x ``height`` arena.

    ``kinds[row, col]`` (uint8: KIND_NONE, KIND_ATTRACTIVE, KIND_REPULSIVE) and
    ``conc[row, col]`` (uint8, 0..sigma_max) hold the committed state; the row comes
    from y and the column from x, so ``kinds[0, 0]`` is the cell at the origin.
    Treat both arrays as read-only; use :meth:`snapshot` for a consistent copy.
    Points outside the arena mark (and read) the nearest border cell, so a robot
    pressed against a wall still leaves and feels a trail.

    Counters: ``deposits_applied`` (batches applied), ``cells_applied`` (cell
    deposits), ``late`` (batches that arrived after their tick was committed and
    were applied at once), ``duplicates`` (resent batches ignored), ``late_reads``
    (readings for a tick older than the committed horizon), ``evaporations``
    (evaporation boundaries elapsed).
    """

    def __init__(self, width: float, height: float, config: FieldConfig = FieldConfig()) -> None:
        width, height = float(width), float(height)
        if not (math.isfinite(width) and width > 0 and math.isfinite(height) and height > 0):
            raise ValueError(f"arena must have positive finite size, got {width} x {height}")
        self.width = width
        self.height = height
        self.config = config
        self.cell_size = float(config.cell_size)
        self.sigma_max = int(config.sigma_max)
        self.rows = max(1, math.ceil(height / self.cell_size))
        self.cols = max(1, math.ceil(width / self.cell_size))
        self.kinds = np.zeros((self.rows, self.cols), dtype=np.uint8)
        self.conc = np.zeros((self.rows, self.cols), dtype=np.uint8)
        # Flat views (same memory) so cell indices are single integers.
        self._kflat = self.kinds.reshape(-1)
        self._cflat = self.conc.reshape(-1)
        # The largest (column, row) a point can fall in, as floats for clamping.
        self._upper = np.array([self.cols - 1.0, self.rows - 1.0])

        # Pending batches, a heap ordered by (tick, robot, seq); (robot, seq) is unique,
        # so the comparison never reaches the kind or the index array.
        self._pending: list[tuple[int, int, int, int, np.ndarray]] = []
        self._horizon = 0  # every batch with tick < horizon has been applied
        self._seen: dict[int, _SeenSeqs] = {}

        self._per_point = config.deposit_increment == "point"
        self._sense_radius = float(config.sense_radius)
        self._mark_radius = float(config.mark_radius)

        self._evaporating = config.evaporation_rate > 0.0
        self._evaporate_every = int(config.evaporation_every)
        self._evaporated_to = 0  # the last evaporation boundary applied (a tick)
        keep = 1.0 - float(config.evaporation_rate)
        # c -> floor(c * (1 - rate)) as a lookup table: exact, deterministic and fast.
        self._decay = np.array([math.floor(c * keep) for c in range(256)], dtype=np.uint8)

        self.deposits_applied = 0
        self.cells_applied = 0
        self.late = 0
        self.duplicates = 0
        self.late_reads = 0
        self.evaporations = 0

    # ------------------------------------------------------------------ geometry

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """``(row, col)`` of the cell under (x, y), clamped to the border cells.

        Plain Python arithmetic: a single point through numpy costs microseconds.
        The result equals :meth:`cells_of` (same IEEE division, same clamping).
        """
        cx = x / self.cell_size
        cy = y / self.cell_size
        if cx != cx or cy != cy:
            raise ValueError(f"point ({x}, {y}) is not a number")
        cols, rows = self.cols, self.rows
        col = int(cx) if 0.0 <= cx < cols else (0 if cx < 0.0 else cols - 1)
        row = int(cy) if 0.0 <= cy < rows else (0 if cy < 0.0 else rows - 1)
        return row, col

    def _flat_indices(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Flat cell indices of the points (xs[i], ys[i]), clamped, not deduplicated."""
        qx = xs / self.cell_size
        qy = ys / self.cell_size
        if np.isnan(qx).any() or np.isnan(qy).any():
            raise ValueError("points must not be NaN")
        # Clamp before the cast (huge values would overflow it); truncating a
        # non-negative number is its floor, as int() in cell_of.
        col = np.minimum(np.maximum(qx, 0.0), self.cols - 1.0).astype(np.intp)
        row = np.minimum(np.maximum(qy, 0.0), self.rows - 1.0).astype(np.intp)
        return row * self.cols + col

    def cells_of(self, points: Sequence[Sequence[float]] | np.ndarray) -> np.ndarray:
        """Sorted distinct flat cell indices (``row * cols + col``) under ``points``; with
        ``deposit_increment = "point"``, one index per point, in the points' order.

        The whole (n, 2) array goes through each numpy operation once: a 10-point
        batch is dominated by per-call overhead, not by the arithmetic.
        """
        pts = np.asarray(points, dtype=np.float64)
        if pts.size == 0:
            return np.empty(0, dtype=np.intp)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"points must be a sequence of (x, y) pairs, got shape {pts.shape}")
        q = pts / self.cell_size
        if np.isnan(q).any():
            raise ValueError("points must not be NaN")
        if self._mark_radius > 0.0:  # each point marks the cells of a disc around it
            flat = np.concatenate([self._disc_cells(x, y, self._mark_radius)
                                   for x, y in pts.tolist()])
            return flat if self._per_point else np.unique(flat)
        np.maximum(q, 0.0, out=q)
        np.minimum(q, self._upper, out=q)
        qi = q.astype(np.intp)
        flat = qi[:, 1] * self.cols + qi[:, 0]
        return flat if self._per_point else np.unique(flat)

    # ------------------------------------------------------------------ deposits

    def deposit(self, tick: int, robot: int, seq: int, kind: str | int,
                points: Sequence[Sequence[float]] | np.ndarray) -> tuple[int, bool]:
        """Record one marking action; returns ``(distinct cells, duplicate)``.

        The batch is held until a reading for a later tick commits it (see the module
        docstring). A batch whose tick is already committed arrived late: it is
        applied at once and counted in ``late``. A ``(robot, seq)`` already received
        is a resent batch: it is not applied again and ``duplicate`` is True.
        Raises ValueError on an unknown kind, a kind of none, or NaN points, before
        anything is recorded.
        """
        return self.deposit_cells(tick, robot, seq, *self.resolve(kind, seq, points))

    def resolve(self, kind: str | int, seq: int,
                points: Sequence[Sequence[float]] | np.ndarray) -> tuple[int, np.ndarray]:
        """A batch's kind code and distinct flat cells, validated as :meth:`deposit` does."""
        code = kind_code(kind)
        if code == KIND_NONE:
            raise ValueError("cannot deposit pheromone of kind none")
        if seq < 0:
            raise ValueError(f"seq must be >= 0, got {seq}")
        return code, self.cells_of(points)

    def deposit_cells(self, tick: int, robot: int, seq: int, code: int,
                      idx: np.ndarray) -> tuple[int, bool]:
        """:meth:`deposit` of already resolved, distinct flat cell indices (a journal's
        replay); ``code`` is KIND_ATTRACTIVE or KIND_REPULSIVE."""
        # Distinct cells, as the ack reports them (a per-point batch lists a cell once per point).
        cells = int(np.unique(idx).size) if self._per_point else int(idx.size)
        seen = self._seen.get(robot)
        if seen is None:
            seen = self._seen[robot] = _SeenSeqs()
        if not seen.add(seq):
            self.duplicates += 1
            return cells, True
        if tick < self._horizon:
            self.late += 1
            self._apply(code, idx)
        else:
            heapq.heappush(self._pending, (tick, robot, seq, code, idx))
        return cells, False

    def _apply(self, code: int, idx: np.ndarray) -> None:
        """Apply one deposit of ``code`` to each (distinct) flat cell in ``idx``."""
        if self._per_point:
            self._apply_counted(code, idx)
            return
        k, c, sigma = self._kflat, self._cflat, self.sigma_max
        ks = k[idx]
        cs = c[idx]
        # Adding the boolean (cs < sigma) increments without ever overflowing uint8.
        if code == KIND_ATTRACTIVE:
            same = ks == KIND_ATTRACTIVE
            empty = ks == KIND_NONE
            c[idx] = np.where(same, cs + (cs < sigma), np.where(empty, 1, cs))
            k[idx] = np.where(empty, KIND_ATTRACTIVE, ks)
        else:  # repulsive: increments repulsive cells, replaces anything else
            c[idx] = np.where(ks == KIND_REPULSIVE, cs + (cs < sigma), 1)
            k[idx] = KIND_REPULSIVE
        self.deposits_applied += 1
        self.cells_applied += int(idx.size)

    def _apply_counted(self, code: int, idx: np.ndarray) -> None:
        """:meth:`_apply` where a cell listed n times receives n deposits in a row: on its
        own kind c -> min(c + n, sigma); a repulsive run on anything else -> min(n, sigma)
        (the first replaces, the rest add); an attractive run on repulsive changes nothing."""
        cells, counts = np.unique(idx, return_counts=True)
        k, c, sigma = self._kflat, self._cflat, self.sigma_max
        ks = k[cells]
        cs = c[cells].astype(np.int64)
        if code == KIND_ATTRACTIVE:
            grown = np.where(ks == KIND_ATTRACTIVE, cs + counts,
                             np.where(ks == KIND_NONE, counts, cs))
            k[cells] = np.where(ks == KIND_NONE, KIND_ATTRACTIVE, ks)
        else:
            grown = np.where(ks == KIND_REPULSIVE, cs + counts, counts)
            k[cells] = KIND_REPULSIVE
        c[cells] = np.minimum(grown, sigma).astype(np.uint8)
        self.deposits_applied += 1
        self.cells_applied += int(idx.size)

    # ------------------------------------------------------------------ commit

    def _advance(self, tick: int) -> None:
        """Commit every pending batch with tick < ``tick``; the horizon becomes ``tick``."""
        heap = self._pending
        evaporating = self._evaporating
        while heap and heap[0][0] < tick:
            batch_tick, _robot, _seq, code, idx = heapq.heappop(heap)
            if evaporating:
                self._evaporate_until(batch_tick)
            self._apply(code, idx)
        if evaporating:
            self._evaporate_until(tick)
        self._horizon = tick

    def _evaporate_until(self, tick: int) -> None:
        """Apply every evaporation boundary ``k * evaporation_every`` in (done, tick].

        A boundary at tick B lies between ticks B-1 and B: it acts after the deposits
        of tick B-1 and before those of tick B, so readings for tick B see it.
        """
        every = self._evaporate_every
        n = tick // every - self._evaporated_to // every
        if n <= 0:
            return
        self._evaporated_to = (tick // every) * every
        self.evaporations += n
        c = self._cflat
        # Each decay strictly lowers every positive concentration, so after 255 of them
        # the field is empty: a long jump in time costs at most 255 passes.
        for _ in range(min(n, 256)):
            if not c.any():
                break
            c[:] = self._decay[c]
        self._kflat[c == 0] = KIND_NONE

    def commit_all(self) -> None:
        """Apply everything pending (end of a run); the horizon passes the newest batch.

        Afterwards a batch for a tick already committed is late and applied at once.
        Evaporation is applied up to the newest batch's tick, not beyond it.
        """
        heap = self._pending
        if not heap:
            return
        newest = max(batch[0] for batch in heap)
        while heap:
            batch_tick, _robot, _seq, code, idx = heapq.heappop(heap)
            if self._evaporating:
                self._evaporate_until(batch_tick)
            self._apply(code, idx)
        self._horizon = max(self._horizon, newest + 1)

    # ------------------------------------------------------------------ reads

    def read(self, x: float, y: float, tick: int) -> tuple[Kind, int]:
        """The pheromone sensor at (x, y) for ``tick``: ``(kind name, concentration)``.

        Commits first every batch of a tick before ``tick``. This is the hot path (one
        call per robot per tick), hence plain Python and no numpy for the point.
        """
        if tick > self._horizon:
            self._advance(tick)
        elif tick < self._horizon:
            self.late_reads += 1
        if self._sense_radius > 0.0:
            return self._read_footprint(x, y)
        row, col = self.cell_of(x, y)
        i = row * self.cols + col
        return KIND_NAMES[self._kflat[i]], int(self._cflat[i])

    def _disc(self, x: float, y: float, r: float) -> tuple[slice, slice, np.ndarray]:
        """The cells whose centre lies within ``r`` of (x, y), and the cell under (x, y)
        itself: (row slice, column slice, mask over that block)."""
        row, col = self.cell_of(x, y)
        cs = self.cell_size
        c0, c1 = max(0, math.floor((x - r) / cs)), min(self.cols - 1, math.floor((x + r) / cs))
        r0, r1 = max(0, math.floor((y - r) / cs)), min(self.rows - 1, math.floor((y + r) / cs))
        c0, c1 = min(c0, col), max(c1, col)
        r0, r1 = min(r0, row), max(r1, row)
        dx = (np.arange(c0, c1 + 1) + 0.5) * cs - x
        dy = (np.arange(r0, r1 + 1) + 0.5) * cs - y
        inside = dy[:, None] ** 2 + dx[None, :] ** 2 <= r * r
        inside[row - r0, col - c0] = True
        return slice(r0, r1 + 1), slice(c0, c1 + 1), inside

    def _disc_cells(self, x: float, y: float, r: float) -> np.ndarray:
        """Flat indices of :meth:`_disc`'s cells, row by row."""
        rows, cols, inside = self._disc(x, y, r)
        rr, cc = np.nonzero(inside)
        return (rr + rows.start) * self.cols + (cc + cols.start)

    def _read_footprint(self, x: float, y: float) -> tuple[Kind, int]:
        """The reading over every cell whose centre lies within ``sense_radius`` of (x, y),
        and the cell under (x, y) itself: repulsive prevails, at its highest concentration;
        else attractive at its highest; else none."""
        rows, cols, inside = self._disc(x, y, self._sense_radius)
        kinds = self.kinds[rows, cols]
        conc = self.conc[rows, cols]
        for code in (KIND_REPULSIVE, KIND_ATTRACTIVE):
            mask = inside & (kinds == code)
            if mask.any():
                return KIND_NAMES[code], int(conc[mask].max())
        return NONE, 0

    def read_many(self, xs: Iterable[float] | np.ndarray, ys: Iterable[float] | np.ndarray,
                  tick: int) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised :meth:`read`: arrays of kind codes and concentrations (uint8)."""
        if tick > self._horizon:
            self._advance(tick)
        elif tick < self._horizon:
            self.late_reads += 1
        xa = np.asarray(xs, dtype=np.float64)
        ya = np.asarray(ys, dtype=np.float64)
        if self._sense_radius > 0.0:
            pairs = [self._read_footprint(x, y) for x, y in zip(xa.tolist(), ya.tolist())]
            return (np.array([KIND_CODES[k] for k, _ in pairs], dtype=np.uint8),
                    np.array([c for _, c in pairs], dtype=np.uint8))
        idx = self._flat_indices(xa, ya)
        return self._kflat[idx], self._cflat[idx]

    def read_list(self, xs: Sequence[float], ys: Sequence[float], tick: int,
                  ) -> tuple[list[Kind], list[int]]:
        """:meth:`read_many` as kind names and ints, point by point in plain Python as
        :meth:`read` (the same cells: :meth:`cell_of` equals the vectorised clamping). For
        the few points of a tick's batched read, cheaper than numpy's per-call cost,
        which in a store woken once a tick is paid with cold caches."""
        if tick > self._horizon:
            self._advance(tick)
        elif tick < self._horizon:
            self.late_reads += 1
        if self._sense_radius > 0.0:
            pairs = [self._read_footprint(x, y) for x, y in zip(xs, ys)]
            return [k for k, _ in pairs], [c for _, c in pairs]
        cols, kflat, cflat, cell_of = self.cols, self._kflat, self._cflat, self.cell_of
        kinds, concentrations = [], []
        for x, y in zip(xs, ys):
            row, col = cell_of(x, y)
            i = row * cols + col
            kinds.append(KIND_NAMES[kflat[i]])
            concentrations.append(int(cflat[i]))
        return kinds, concentrations

    def advance_to(self, tick: int) -> None:
        """Commit as a reading for ``tick`` would (a journal's replay of one)."""
        if tick > self._horizon:
            self._advance(tick)

    # ------------------------------------------------------------------ state

    def state(self) -> dict:
        """Everything that decides this field's future, as plain msgpack-able values;
        :meth:`restore` brings a field of the same geometry and config back to it."""
        return {"kinds": self.kinds.tobytes(), "conc": self.conc.tobytes(),
                "pending": [[t, r, s, c, np.asarray(i, dtype=np.int64).tobytes()]
                            for t, r, s, c, i in self._pending],
                "horizon": self._horizon, "evaporated_to": self._evaporated_to,
                "seen": [[robot, s.low, sorted(s.above)] for robot, s in self._seen.items()],
                "counters": self.stats()}

    def restore(self, state: dict) -> None:
        """Load a :meth:`state`. Raises ValueError when it does not fit this field."""
        try:
            kinds = np.frombuffer(state["kinds"], dtype=np.uint8)
            conc = np.frombuffer(state["conc"], dtype=np.uint8)
            if kinds.size != self.kinds.size or conc.size != self.conc.size:
                raise ValueError(f"{kinds.size} cells saved, this field has {self.kinds.size}")
            if (kinds > KIND_REPULSIVE).any() or (conc > self.sigma_max).any():
                raise ValueError("cell kinds or concentrations out of range")
            pending = []
            for t, r, s, c, raw in state["pending"]:
                idx = np.frombuffer(raw, dtype=np.int64).astype(np.intp)
                if idx.size and (idx.min() < 0 or idx.max() >= self.kinds.size):
                    raise ValueError("a pending batch marks cells outside the field")
                pending.append((int(t), int(r), int(s), kind_code(int(c)), idx))
            seen = {}
            for robot, low, above in state["seen"]:
                entry = seen[int(robot)] = _SeenSeqs()
                entry.low, entry.above = int(low), {int(a) for a in above}
            counters = state["counters"]
            horizon, evaporated_to = int(state["horizon"]), int(state["evaporated_to"])
        except (KeyError, TypeError) as exc:
            raise ValueError(f"not a pheromone field state: {exc!r}") from None
        self.kinds[:] = kinds.reshape(self.kinds.shape)
        self.conc[:] = conc.reshape(self.conc.shape)
        heapq.heapify(pending)
        self._pending = pending
        self._seen = seen
        self._horizon, self._evaporated_to = horizon, evaporated_to
        for name in ("deposits_applied", "cells_applied", "late", "duplicates", "late_reads",
                     "evaporations"):
            setattr(self, name, int(counters.get(name, 0)))

    # ------------------------------------------------------------------ views

    def snapshot(self, commit: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Copies of ``(kinds, conc)`` with every pending batch applied.

        ``commit=True`` commits them in this field (the end of a run). ``commit=False``
        applies them to a private copy and leaves this field untouched, so a monitor
        can look at the field in the middle of a run without making the readings of
        the current tick see deposits of that same tick.
        """
        if commit:
            self.commit_all()
            return self.kinds.copy(), self.conc.copy()
        preview = self._copy()
        preview.commit_all()
        return preview.kinds, preview.conc

    def __getstate__(self) -> dict:
        # Copied and pickled without the flat views: a copy of a view is an array of its own,
        # so the copy's deposits would go to arrays that its kinds and conc never show.
        state = self.__dict__.copy()
        del state["_kflat"], state["_cflat"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._kflat = self.kinds.reshape(-1)
        self._cflat = self.conc.reshape(-1)

    def _copy(self) -> PheromoneField:
        clone = object.__new__(PheromoneField)
        clone.__dict__.update(self.__dict__)
        clone.kinds = self.kinds.copy()
        clone.conc = self.conc.copy()
        clone._kflat = clone.kinds.reshape(-1)
        clone._cflat = clone.conc.reshape(-1)
        clone._pending = list(self._pending)  # a copied heap is still a heap
        clone._seen = {}  # not needed to commit; never shared
        return clone

    @property
    def horizon(self) -> int:
        """Every batch of a tick below this has been applied."""
        return self._horizon

    @property
    def pending(self) -> int:
        """How many batches wait for a later reading to commit them."""
        return len(self._pending)

    def stats(self) -> dict[str, int]:
        return {"deposits_applied": self.deposits_applied, "cells_applied": self.cells_applied,
                "late": self.late, "duplicates": self.duplicates, "late_reads": self.late_reads,
                "evaporations": self.evaporations, "pending": self.pending,
                "horizon": self._horizon}
