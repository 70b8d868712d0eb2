"""The seed-to-seed spread of each variant's calibration distance (docs/EXPERIMENTS.md).

    python tools/distance_spread.py runs/cal-stage1/calibration.json

Resamples each variant's seeds with replacement (400 times, a fixed generator, so the figures
repeat) and recomputes the distance of python -m antnav.experiments calibrate: the mean over
the nine cells of |ln(ours / paper scaled)|, ours floored at the report's floor. Prints, per
variant, the distance, the standard deviation of the resampled distances, and the steering share
per table.
"""

from __future__ import annotations

import json
import math
import random
import sys


def distance(cells: dict, picks: list[int], floor: float) -> float:
    logs = []
    for table in cells.values():
        for cell in table.values():
            values = [cell["values"][i] for i in picks]
            ours = max(sum(values) / len(values), floor)
            logs.append(abs(math.log(ours / cell["paper_scaled"])))
    return sum(logs) / len(logs)


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    report = json.loads(open(argv[0]).read())
    floor = float(report.get("floor", 0.5))
    rng = random.Random(0)
    for v in sorted(report["variants"], key=lambda v: (v["failed"], v["distance"] or math.inf)):
        if v["failed"]:
            print(f"{v['name']:24s} failed")
            continue
        seeds = len(next(iter(next(iter(v["cells"].values())).values()))["values"])
        boots = [distance(v["cells"], [rng.randrange(seeds) for _ in range(seeds)], floor)
                 for _ in range(400)]
        mean = sum(boots) / len(boots)
        sd = math.sqrt(sum((b - mean) ** 2 for b in boots) / len(boots))
        steering = "/".join(f"{(d.get('steering_share') or 0):.2f}"
                            for d in v["diagnostics"].values())
        print(f"{v['name']:24s} distance {v['distance']:.3f}  spread {sd:.3f}  "
              f"steering {steering}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
