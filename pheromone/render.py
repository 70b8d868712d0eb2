"""Figure-5-style maps of a pheromone field (paper, section 4: "Concentration of
pheromone trails after simulation"): attractive cells in blue, repulsive in red,
stronger tint for higher concentration, obstacles as black rectangles and targets
as circles numbered in their capture order.

matplotlib is imported inside the function and only through its object API with
the Agg canvas, so rendering works headless and never touches pyplot's global
state or the process-wide backend.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .field import KIND_ATTRACTIVE, KIND_REPULSIVE

# The colour of each kind at full concentration (sigma_max); lower ones are mixed with
# white, starting from LIGHTEST so that concentration 1 is still visible.
ATTRACTIVE_RGB = (0.05, 0.25, 0.85)
REPULSIVE_RGB = (0.85, 0.05, 0.05)
LIGHTEST = 0.18
DEFAULT_TARGET_RADIUS = 50.0  # chosen: the capture radius (docs/CONFIG.md)


def field_rgb(kinds: np.ndarray, conc: np.ndarray, sigma_max: int = 40) -> np.ndarray:
    """An (rows, cols, 3) float image: white where empty, blue/red shaded by concentration."""
    kinds = np.asarray(kinds)
    conc = np.asarray(conc, dtype=np.float64)
    strength = LIGHTEST + (1.0 - LIGHTEST) * np.clip(conc / float(sigma_max), 0.0, 1.0)
    img = np.ones(kinds.shape + (3,), dtype=np.float64)
    for code, rgb in ((KIND_ATTRACTIVE, ATTRACTIVE_RGB), (KIND_REPULSIVE, REPULSIVE_RGB)):
        mask = (kinds == code) & (conc > 0)
        s = strength[mask][:, None]
        img[mask] = (1.0 - s) * 1.0 + s * np.asarray(rgb)
    return img


def field_figure(width: float, height: float, figure_class: type | None = None):
    """An empty matplotlib Figure (Agg canvas, no pyplot) sized for an arena of
    ``width`` x ``height``, with room for the title and the legend; ``figure_class``: a
    subclass of Figure to make instead."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    aspect = height / width if width > 0 else 1.0
    fig_w = 8.0
    fig_h = min(max(fig_w * aspect, 3.0), 14.0) + 0.8  # room for title and legend
    fig = (figure_class or Figure)(figsize=(fig_w, fig_h), dpi=100, facecolor="white")
    FigureCanvasAgg(fig)
    return fig


def draw_field(ax, kinds: np.ndarray, conc: np.ndarray, cell_size: float, width: float,
               height: float, sigma_max: int = 40, obstacles: Sequence[Sequence[float]] = (),
               targets: Sequence[Sequence[float]] = (), title: str | None = None) -> None:
    """Draw the map of the field on the matplotlib Axes ``ax`` (arguments as
    :func:`render_field`'s)."""
    from matplotlib.patches import Circle, Patch, Rectangle

    kinds = np.asarray(kinds)
    conc = np.asarray(conc)
    if kinds.ndim != 2 or kinds.shape != conc.shape:
        raise ValueError(f"kinds and conc must be (rows, cols) arrays of one shape, "
                         f"got {kinds.shape} and {conc.shape}")
    rows, cols = kinds.shape
    ax.set_facecolor("white")

    # The grid may overhang the arena by part of a cell (ceil); the axes limits crop it.
    ax.imshow(field_rgb(kinds, conc, sigma_max), origin="lower", interpolation="nearest",
              extent=(0.0, cols * cell_size, 0.0, rows * cell_size), zorder=1)

    for x0, y0, x1, y1 in obstacles:
        ax.add_patch(Rectangle((min(x0, x1), min(y0, y1)), abs(x1 - x0), abs(y1 - y0),
                               facecolor="black", edgecolor="black", zorder=3))

    for n, target in enumerate(targets, start=1):
        x, y = float(target[0]), float(target[1])
        radius = float(target[2]) if len(target) > 2 else DEFAULT_TARGET_RADIUS
        # A light, translucent disc: the trails under a target stay visible.
        ax.add_patch(Circle((x, y), radius, facecolor=(1.0, 0.85, 0.2, 0.25),
                            edgecolor="darkgoldenrod", linewidth=1.5, zorder=4))
        ax.text(x, y, str(n), ha="center", va="center", fontsize=11, fontweight="bold",
                color="black", zorder=5)

    ax.add_patch(Rectangle((0.0, 0.0), width, height, fill=False, edgecolor="black",
                           linewidth=2.0, zorder=6))
    margin = 0.02 * max(width, height)
    ax.set_xlim(-margin, width + margin)
    ax.set_ylim(-margin, height + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x (d.u.)")
    ax.set_ylabel("y (d.u.)")
    if title:
        ax.set_title(title)
    ax.legend(handles=[Patch(facecolor=ATTRACTIVE_RGB, label="attractive"),
                       Patch(facecolor=REPULSIVE_RGB, label="repulsive"),
                       Patch(facecolor="black", label="obstacle")],
              loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=3, frameon=False,
              fontsize=9, title=f"tint by concentration, strongest = {sigma_max}",
              title_fontsize=9)


def render_field(path: str | Path, kinds: np.ndarray, conc: np.ndarray, cell_size: float,
                 width: float, height: float, sigma_max: int = 40,
                 obstacles: Sequence[Sequence[float]] = (),
                 targets: Sequence[Sequence[float]] = (),
                 title: str | None = None) -> Path:
    """Write a PNG map of the field to ``path`` and return the path.

    ``kinds``/``conc`` are (rows, cols) arrays with row 0 at y = 0; ``obstacles`` are
    ``(x0, y0, x1, y1)`` rectangles; ``targets`` are ``(x, y)`` or ``(x, y, radius)``,
    labelled 1..n in the given (capture) order. The y axis points up, as in the world.
    """
    path = Path(path)
    fig = field_figure(width, height)
    draw_field(fig.add_subplot(1, 1, 1), kinds, conc, cell_size, width, height, sigma_max,
               obstacles, targets, title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png", facecolor="white")
    return path
