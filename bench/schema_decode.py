"""Decode and encode speed of the declared messages (antnav/base/protocol.py, msgspec Structs)
against an earlier antnav/base/protocol.py read from git: by default the hand-written checks and
fast paths of commit dbcc97b; ``--old 5e16383`` the dataclasses with msgspec shadow structs
that came before the Structs.

    python bench/schema_decode.py [--number N] [--repeat R] [--old COMMIT]

For each message a process decodes every tick (a robot's Sense, the world's Act, the store's
batched read and a Deposit; a Sense with events, the slow path of the hand-written decoder,
too), the median of several timed loops in microseconds per message: decoding bytes into the
message the processes use (all checks included), and encoding it back. Old and new are timed
alternately, loop by loop, so a load change on the machine hits both. Then a sample of bad
Acts, with whether each refuses it and the new reason.
"""

from __future__ import annotations

import argparse
import importlib
import math
import statistics
import subprocess
import sys
import tempfile
import timeit
from pathlib import Path

import msgpack

from antnav.base import protocol as new

HERE = Path(__file__).resolve().parent

# The protocol module (then antnav/protocol.py) before its messages were declared (revision
# 1.5, hand-written checks and fast paths), read from the repository's history.
HANDWRITTEN_AT = "dbcc97b"


def load_old(rev: str = HANDWRITTEN_AT):
    """antnav/protocol.py at ``rev`` (with the antnav/schema.py it imported, if any), as the
    module ``old_antnav.protocol``."""
    package = Path(tempfile.mkdtemp()) / "old_antnav"
    package.mkdir()
    (package / "__init__.py").write_text("")
    for name in ("protocol.py", "schema.py"):
        try:
            source = subprocess.run(["git", "show", f"{rev}:antnav/{name}"], cwd=HERE.parent,
                                    capture_output=True, text=True, check=True).stdout
        except (OSError, subprocess.CalledProcessError) as exc:
            if name == "schema.py":
                continue  # before the declarations, and after the Structs: none
            sys.exit(f"error: cannot read antnav/{name} at {rev} from git: {exc}")
        (package / name).write_text(source)
    # A package of its own, imported from its folder (its modules import one another).
    spec = importlib.util.spec_from_file_location("old_antnav", package / "__init__.py",
                                                  submodule_search_locations=[str(package)])
    module = importlib.util.module_from_spec(spec)
    sys.modules["old_antnav"] = module
    spec.loader.exec_module(module)
    return importlib.import_module("old_antnav.protocol")


def cases(p):
    """(name, message class, message, payload) for protocol module ``p``."""
    sense = dict(tick=123, robot=3, ir=[0, 10, 900, 1023, 5, 0, 0, 1],
                 light=[0, 0, 20, 100, 350, 100, 20, 0], x=101.5, y=-0.25, heading=359.5,
                 speed=2.0, target=4)
    events = [p.Event("collision", [1023] * 8, [0] * 8, target=-1, other=-1),
              p.Event("contact", [0] * 8, [0] * 8, target=-1, other=2)]
    # What the world puts in a Sense: a SenseReading now, a PheromoneReading before.
    reading = p.SenseReading(kind="attractive", concentration=3) if p is new else \
        p.PheromoneReading(tick=123, kind="attractive", concentration=3)
    out = [
        ("Sense (with reading)", p.Sense(**sense, events=[], reading=reading)),
        ("Sense (2 events)", p.Sense(**sense, events=events)),
        ("Act", p.Act(tick=123, robot=3, turn=-3.5, speed_step=1, retrace=0, events=[])),
        ("PheromoneBatchQuery (5 robots)", p.PheromoneBatchQuery(
            tick=123, robots=list(range(5)), x=[float(i) * 10.5 for i in range(5)],
            y=[float(i) * 3.25 for i in range(5)])),
        ("PheromoneBatchQuery (50 robots)", p.PheromoneBatchQuery(
            tick=123, robots=list(range(50)), x=[float(i) * 10.5 for i in range(50)],
            y=[float(i) * 3.25 for i in range(50)])),
        ("Deposit (10 points)", p.Deposit(tick=123, robot=3, seq=99, kind="attractive",
                                          points=[(float(i), i + 0.5) for i in range(10)])),
        ("PheromoneReading", p.PheromoneReading(tick=123, kind="repulsive", concentration=7)),
        ("DepositAck", p.DepositAck(robot=3, seq=99, cells=10, duplicate=False)),
    ]
    return [(name, type(m), m, p.encode(m)) for name, m in out]


def per_call_us(fn, number: int, repeat: int) -> list[float]:
    return [t / number * 1e6 for t in timeit.repeat(fn, number=number, repeat=repeat)]


def alternate(a, b, number: int, repeat: int) -> tuple[float, float]:
    """Medians of ``a`` and ``b``, timed in alternating loops."""
    ta, tb = [], []
    for _ in range(repeat):
        ta += per_call_us(a, number, 1)
        tb += per_call_us(b, number, 1)
    return statistics.median(ta), statistics.median(tb)


def refused(decode, payload) -> str:
    try:
        decode(payload)
    except ValueError as exc:  # either module's ProtocolError
        return str(exc)
    return ""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--number", type=int, default=20_000, help="calls per timed loop")
    parser.add_argument("--repeat", type=int, default=7, help="timed loops (median)")
    parser.add_argument("--old", default=HANDWRITTEN_AT,
                        help="the commit whose antnav/base/protocol.py is the baseline")
    args = parser.parse_args()
    old = load_old(args.old)
    print(f"{'message':32s} {'decode old':>10s} {'new µs':>7s} {'×':>5s}   "
          f"{'encode old':>10s} {'new µs':>7s}")
    for (name, ocls, omsg, opayload), (_, ncls, nmsg, npayload) in zip(cases(old), cases(new)):
        assert opayload == npayload, f"{name}: the wire changed"
        assert ncls.from_wire(npayload) == nmsg, name
        dec_old, dec_new = alternate(lambda: ocls.from_wire(opayload),
                                     lambda: ncls.from_wire(npayload), args.number, args.repeat)
        enc_old, enc_new = alternate(lambda: old.encode(omsg), lambda: new.encode(nmsg),
                                     args.number, args.repeat)
        print(f"{name:32s} {dec_old:10.2f} {dec_new:7.2f} {dec_old / dec_new:5.1f}   "
              f"{enc_old:10.2f} {enc_new:7.2f}")
    act = msgpack.unpackb(new.encode(new.Act(tick=1, robot=3, turn=-3.5, speed_step=1,
                                             retrace=0, events=[])))
    bad = {"v 1.0": dict(act, v=1.0), "v missing": {k: v for k, v in act.items() if k != "v"},
           "speed_step 1.0": dict(act, speed_step=1.0), "speed_step true": dict(act,
                                                                              speed_step=True),
           "turn NaN": dict(act, turn=math.nan), "events twice": dict(act, events=["monotony"] * 2),
           "events unknown": dict(act, events=["dance"]), "tick -1": dict(act, tick=-1),
           "retrace missing": {k: v for k, v in act.items() if k != "retrace"}}
    print("\nrefused (old / new: new reason):")
    for name, d in bad.items():
        p = msgpack.packb(d)
        was, now = refused(old.Act.from_wire, p), refused(new.Act.from_wire, p)
        print(f"  Act with {name:16s} {bool(was)!s:>5} / {bool(now)!s:>5}: {now}")


if __name__ == "__main__":
    main()
