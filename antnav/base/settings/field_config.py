"""Configuration of the pheromone field (the shared store of trails).

Each number says where it comes from: **paper** (Cazangi et al. 2005, with the
section) or **chosen** (the paper is silent; docs/CONFIG.md gives the reason,
docs/DESIGN.md how the paper is read). Lengths are d.u. (1 d.u. = 1 mm). Each field's
default is the value written beside it, which is the ``default`` profile's.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class FieldConfig:
    # chosen: 10 d.u. cells over the arena; a point of a trajectory marks the cell under it
    # (the paper marks "each discrete point"; a 70 d.u. robot moving 0.5..4 d.u. a step
    # covers a cell in a few steps, so a trail is a connected line of cells).
    cell_size: float = 10.0
    # paper, section 4: the maximum concentration sigma_max is set to 40.
    sigma_max: int = 40
    # chosen: off, as the paper (section 4) turns evaporation off. When > 0, every
    # ``evaporation_every`` ticks each cell's concentration decays c -> floor(c * (1 - rate)),
    # and a cell reaching 0 becomes type none (an optional extension).
    evaporation_rate: float = 0.0
    # chosen: the evaporation period in ticks; only used when evaporation_rate > 0.
    evaporation_every: int = 100
    # reading (paper 3.2): the concentration "is incremented by one each time the respective
    # position receives a pheromone deposit". "cell": a marking action (a retrace, the points
    # before a capture, an intact trail) adds 1 once to each distinct cell it covers (our first
    # reading: concentration counts trails); "point": every point of it adds 1 to the cell
    # under it (a slow robot marks a cell several times). The default profile: "point", the
    # text's words (the off arm cannot calibrate it, docs/EXPERIMENTS.md); legacy: "cell".
    deposit_increment: str = "point"
    # reading (paper 3.2): "the sensor reads the type and concentration of artificial pheromone
    # available at the current position". 0: the cell under the robot's centre; r > 0: every
    # cell whose centre lies within r d.u. of the robot's centre (35 = the body's footprint),
    # repulsive prevailing as in the overlay rule, at the highest concentration of that kind.
    sense_radius: float = 0.0
    # reading (paper 3.2): "marking each discrete point of the trajectory" — what a point
    # marks. 0: the cell under it; r > 0: every cell whose centre lies within r d.u. of it
    # (35 = the body's footprint: a trail as wide as the robot), each point counted as
    # deposit_increment says.
    mark_radius: float = 0.0

    def __post_init__(self) -> None:
        # Validated here so a bad command line fails at start, not in the middle of a run.
        if not (math.isfinite(self.cell_size) and self.cell_size > 0):
            raise ValueError(f"cell_size must be a positive finite number, got {self.cell_size}")
        if isinstance(self.sigma_max, bool) or not isinstance(self.sigma_max, int) \
                or not 1 <= self.sigma_max <= 255:
            # Concentrations are stored as uint8 and travel as 0..255 on the wire.
            raise ValueError(f"sigma_max must be an integer in [1, 255], got {self.sigma_max}")
        if not (math.isfinite(self.evaporation_rate) and 0.0 <= self.evaporation_rate <= 1.0):
            raise ValueError(f"evaporation_rate must be in [0, 1], got {self.evaporation_rate}")
        if isinstance(self.evaporation_every, bool) or not isinstance(self.evaporation_every, int) \
                or self.evaporation_every < 1:
            raise ValueError(f"evaporation_every must be an integer >= 1, "
                             f"got {self.evaporation_every}")

        if self.deposit_increment not in ("cell", "point"):
            raise ValueError(f"deposit_increment must be cell or point, "
                             f"got {self.deposit_increment!r}")
        for name in ("sense_radius", "mark_radius"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value}")

    def to_dict(self) -> dict:
        return asdict(self)
