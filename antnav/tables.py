"""Tables: rows of one kind (a run's robots, events, trails, series; a sweep's runs) with a
column by name, a short text and HTML view, and ``to_pandas()`` where pandas is installed."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from html import escape
from typing import TYPE_CHECKING, Any, overload

import numpy as np

if TYPE_CHECKING:
    import pandas


class Table:
    """Rows of one kind (robots, events, trails): ``records`` is a NumPy record array with a
    field per column, so ``table["tick"]`` is a column and ``table[0]`` a row;
    ``to_pandas()`` gives a DataFrame where pandas is installed (it is not a dependency)."""

    def __init__(self, records: np.ndarray) -> None:
        self.records = records.view(np.recarray)

    @classmethod
    def from_rows(cls, columns: Sequence[str], rows: Sequence[Sequence[Any]],
                  types: Sequence[type] | None = None) -> Table:
        """A table of ``rows`` (one value per column). A column's type is ``types``' (int,
        float, bool or str), or else follows its values: integers, numbers (None becomes
        NaN), booleans or text."""
        values = list(zip(*rows)) if rows else [() for _ in columns]
        kinds: Sequence[type | None] = types or [None] * len(columns)
        dtype = [(name, _column_type(col, kind))
                 for name, col, kind in zip(columns, values, kinds)]
        clean = [tuple(math.nan if v is None and np.dtype(t).kind == "f" else
                       ("" if v is None else v) for v, (_, t) in zip(row, dtype))
                 for row in rows]
        return cls(np.array(clean, dtype=dtype))

    @property
    def columns(self) -> tuple[str, ...]:
        """The columns' names, in order."""
        return tuple(self.records.dtype.names or ())

    def __len__(self) -> int:
        return len(self.records)

    def __iter__(self) -> Iterator[np.record]:
        return iter(self.records)

    @overload
    def __getitem__(self, key: str) -> np.ndarray: ...
    @overload
    def __getitem__(self, key: int | np.integer) -> np.record: ...
    @overload
    def __getitem__(self, key: list[str] | slice | np.ndarray) -> Table: ...

    def __getitem__(self, key: str | int | np.integer | list[str] | slice | np.ndarray,
                    ) -> np.ndarray | np.record | Table:
        """A column by name, a table of several columns by a list of names, a row by index,
        a table of rows by a slice or a boolean mask."""
        if isinstance(key, str):
            return np.asarray(self.records[key])
        if isinstance(key, list) and all(isinstance(k, str) for k in key):
            return Table(np.asarray(self.records[key]).copy())
        selected = self.records[key]
        return selected if isinstance(selected, np.record) else Table(np.asarray(selected))

    def __eq__(self, other: object) -> bool:
        """The same columns holding the same values (NaN equal to NaN)."""
        if not isinstance(other, Table) or self.columns != other.columns:
            return False
        return all(self[c].dtype.kind == other[c].dtype.kind and
                   np.array_equal(self[c], other[c], equal_nan=self[c].dtype.kind == "f")
                   for c in self.columns)

    def rows(self) -> list[dict[str, Any]]:
        """Every row as a dict of plain Python values."""
        return [dict(zip(self.columns, row)) for row in self.records.tolist()]

    def to_pandas(self) -> pandas.DataFrame:
        """The table as a pandas DataFrame, a column per column (pandas must be installed)."""
        try:
            import pandas
        except ImportError:
            raise ImportError("Table.to_pandas() needs pandas (pip install pandas); the same "
                              "data is a NumPy record array in .records") from None
        return pandas.DataFrame({c: self[c] for c in self.columns})

    def __str__(self) -> str:
        return self.text()

    def __repr__(self) -> str:
        return f"Table({len(self)} rows: {', '.join(self.columns)})\n{self.text(limit=5)}"

    def text(self, limit: int = 10, columns: Sequence[str] | None = None) -> str:
        """The first ``limit`` rows (of ``columns``, default all) as aligned text, with a
        line saying how many are left."""
        names = list(self.columns if columns is None else columns)
        shown = self.records[names][:limit].tolist() if names else []
        cells = [names] + [[_cell(v) for v in row] for row in shown]
        widths = [max(len(r[i]) for r in cells) for i in range(len(names))]
        lines = ["  ".join(c.rjust(w) for c, w in zip(row, widths)).rstrip() for row in cells]
        lines += [line for line in [self._more(limit)] if line]
        return "\n".join(lines)

    def html(self, limit: int = 10) -> str:
        """The first ``limit`` rows as an HTML table, with a line saying how many are left
        (what a notebook shows)."""
        head = "".join(f"<th>{escape(c)}</th>" for c in self.columns)
        body = "".join("<tr>" + "".join(f"<td>{escape(_cell(v))}</td>" for v in row) + "</tr>"
                       for row in self.records[:limit].tolist())
        more = self._more(limit)
        note = f"<div style='color:gray'>{escape(more)}</div>" if more else ""
        return (f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"
                f"{note}")

    def _repr_html_(self) -> str:
        return self.html()

    def _more(self, limit: int) -> str:
        if not len(self):
            return "(no rows)"
        if len(self) > limit:
            left = len(self) - limit
            return f"... {left} more row{'' if left == 1 else 's'} ({len(self)} in all)"
        return ""


def html_pairs(pairs: dict[str, Any]) -> str:
    """``name: value`` pairs as a two-column HTML table (a run's summary in a notebook)."""
    rows = "".join(f"<tr><th style='text-align:left'>{escape(str(k))}</th>"
                   f"<td style='text-align:left'>{escape(_cell(v))}</td></tr>"
                   for k, v in pairs.items())
    return f"<table>{rows}</table>"


def _column_type(values: Sequence[Any], kind: type | None = None) -> Any:
    given = [v for v in values if v is not None]
    if kind is not None and kind is not str:
        return {int: np.int64, float: np.float64, bool: np.bool_}[kind]
    if given and all(isinstance(v, bool) for v in given):
        return np.bool_
    if given and all(isinstance(v, int) and not isinstance(v, bool) for v in given) \
            and len(given) == len(values):
        return np.int64
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in given):
        return np.float64
    return f"U{max((len(str(v)) for v in given), default=1)}"


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.6g}"
    return str(value)


