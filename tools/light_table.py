"""The eight light readings of a robot facing its target, per light model (its
light_half_distance and light_exponent), as docs/CONFIG.md shows them, and the
capture_light_threshold that captures a robot driving straight at its target nearest to it
under each model.

    python tools/light_table.py [--distances 100 300 700] [--half 200 1500] [--exponent 1 4]

Readings come from world.sensing (the reference the compiled kernels equal bit for bit).
"""

from __future__ import annotations

import argparse
from dataclasses import replace

from antnav.base.settings.world_config import BodyConfig, WorldConfig
from antnav.world.sensing import (
    facing_light_peak,
    facing_light_reading,
    facing_light_readings,
)


def table(distances: list[float], halves: list[float], exponents: list[float]) -> str:
    radius = WorldConfig().capture_radius
    rows = ["| `light_half_distance` | `light_exponent` | distance (d.u.) | readings 0..7 "
            "(0 left, 2-3 front, 5 right, 6-7 rear) |", "|---|---|---|---|"]
    thresholds = []
    for half in halves:
        for exponent in exponents:
            body = replace(BodyConfig(), light_half_distance=half, light_exponent=exponent)
            for d in distances:
                readings = ", ".join(str(v) for v in facing_light_readings(d, body))
                rows.append(f"| {half:g} | {exponent:g} | {d:g} | {readings} |")
            peak, at = facing_light_peak(body)
            thresholds.append(f"| {half:g} | {exponent:g} | "
                              f"{facing_light_reading(radius, body)} | {peak} at {at:g} |")
    return "\n".join([*rows, "", "The `capture_light_threshold` for each model: the front "
                      f"reading at the centre capture's {radius:g} d.u., and the peak a robot "
                      "driving straight at its target reaches (where a light capture at it "
                      "happens head-on):", "",
                      "| `light_half_distance` | `light_exponent` | "
                      f"reading at {radius:g} | peak at distance |", "|---|---|---|---|",
                      *thresholds])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--distances", type=float, nargs="+", default=[100.0, 300.0, 700.0])
    parser.add_argument("--half", type=float, nargs="+", default=[200.0, 1500.0])
    parser.add_argument("--exponent", type=float, nargs="+", default=[1.0, 4.0])
    args = parser.parse_args(argv)
    print(table(args.distances, args.half, args.exponent))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
