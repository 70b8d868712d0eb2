"""What the paper reports (section 4), and which scenario each table ran on."""

from __future__ import annotations

from dataclasses import dataclass

COLUMNS = ("collisions", "captures", "monotony", "intact_trails", "mean_distance")
LABELS = {"collisions": "Collision", "captures": "Capture", "monotony": "Monotony",
          "intact_trails": "Intact trails", "mean_distance": "Mean distance"}


@dataclass(frozen=True)
class PaperTable:
    name: str            # "table2"
    title: str
    scenario: str        # built-in scenario
    robots: int
    ticks: int           # the paper's iterations
    off: tuple[tuple[float | None, ...], ...]  # per run, in COLUMNS order (None: not reported)
    on: tuple[tuple[float | None, ...], ...]

    def mean(self, pheromone: bool, column: str) -> float | None:
        rows = self.on if pheromone else self.off
        values = [row[COLUMNS.index(column)] for row in rows]
        reported = [v for v in values if v is not None]
        return None if len(reported) < len(values) else sum(reported) / len(reported)

    def increment(self, column: str) -> float | None:
        off, on = self.mean(False, column), self.mean(True, column)
        if off is None or on is None or off == 0:
            return None
        return 100.0 * (on - off) / off


TABLES = {
    "table2": PaperTable(
        "table2", "Table 2: three obstacles, six targets (Figure 4)", "fig4", 4, 150_000,
        off=((509, 446, 261, None, None), (518, 489, 241, None, None),
             (587, 548, 234, None, None)),
        on=((487, 580, 250, None, None), (578, 770, 210, None, None),
            (445, 666, 229, None, None))),
    "table3": PaperTable(
        "table3", "Table 3: one obstacle between two targets (Figure 6a)", "fig6a-wide", 5,
        40_000,
        off=((139, 156, 105, 30, 617.31), (99, 109, 81, 51, 640.86), (118, 140, 85, 72, 548.72)),
        on=((70, 234, 58, 163, 494.53), (128, 183, 87, 103, 404.29),
            (148, 293, 49, 205, 344.58))),
    "table4": PaperTable(
        "table4", "Table 4: four targets 200 d.u. apart, no obstacles (Figure 6b)", "fig6b", 3,
        50_000,
        off=((39, 249, 57, 204, 291.23), (45, 233, 84, 184, 231.46), (21, 258, 82, 239, 235)),
        on=((25, 468, 30, 444, 234.52), (40, 344, 55, 305, 220.84), (40, 425, 37, 396, 201.91))),
}
