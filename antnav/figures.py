"""Figures that show themselves in a notebook: a figure antnav returns is made without
pyplot (no global state, no backend chosen for the caller), so IPython's inline backend,
which hooks pyplot, may not know it; this one offers its own picture."""

from __future__ import annotations

import io

from matplotlib.figure import Figure


class ShownFigure(Figure):
    """A matplotlib Figure with ``_repr_png_``: a cell ending in one shows the picture."""

    def _repr_png_(self) -> bytes:
        buffer = io.BytesIO()
        self.savefig(buffer, format="png", facecolor="white")
        return buffer.getvalue()
