"""Decode speed of today's hand-written checks (antnav/protocol.py) against msgspec structs.

    python bench/schema_decode.py            # needs `pip install msgspec`; not a dependency

For each message a process decodes every tick (a robot's Sense, the world's Act, the store's
batched read and a Deposit), the median of several timed loops, in microseconds per message,
and whether msgspec refuses what our decoders refuse (a sample of the rejections the tests
check). msgspec is measured with the constraints the protocol states (types, ranges, list
lengths, allowed strings); finiteness has no msgspec constraint, so a NaN check after decoding
is included. msgspec's decode returns its own structs: the cost of turning them into the
dataclasses the processes use is not included (it would be if we adopted it half-way).
"""

from __future__ import annotations

import math
import statistics
import sys
import timeit
from pathlib import Path
from typing import Annotated, Literal

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import msgpack  # noqa: E402

from antnav.protocol import (  # noqa: E402
    Act,
    Deposit,
    PheromoneBatchQuery,
    PheromoneReading,
    ProtocolError,
    Sense,
    encode,
)

try:
    import msgspec
except ImportError:
    sys.exit("this benchmark needs msgspec: pip install msgspec")

Ir = Annotated[int, msgspec.Meta(ge=0, le=1023)]
Light = Annotated[int, msgspec.Meta(ge=0, le=500)]
Nat = Annotated[int, msgspec.Meta(ge=0)]
V1 = Annotated[int, msgspec.Meta(ge=1, le=1)]


class MReading(msgspec.Struct):
    kind: Literal["none", "attractive", "repulsive"]
    concentration: Annotated[int, msgspec.Meta(ge=0, le=255)]


class MSense(msgspec.Struct):
    v: V1
    tick: Nat
    robot: Nat
    ir: Annotated[list[Ir], msgspec.Meta(min_length=8, max_length=8)]
    light: Annotated[list[Light], msgspec.Meta(min_length=8, max_length=8)]
    x: float
    y: float
    heading: float
    speed: float
    target: Nat
    events: list[dict]
    reading: MReading | None = None


class MAct(msgspec.Struct):
    v: V1
    tick: Nat
    robot: Nat
    turn: float
    speed_step: int
    retrace: int
    events: Annotated[list[Literal["monotony"]], msgspec.Meta(max_length=1)]


class MBatch(msgspec.Struct):
    v: V1
    tick: Nat
    robots: list[Nat]
    x: list[float]
    y: list[float]


class MDeposit(msgspec.Struct):
    v: V1
    tick: Nat
    robot: Nat
    seq: Nat
    kind: Literal["attractive", "repulsive"]
    points: Annotated[list[tuple[float, float]], msgspec.Meta(max_length=100_000)]


def finite(*values: float) -> bool:
    return all(map(math.isfinite, values))


def ours_and_theirs():
    sense = encode(Sense(tick=123, robot=3, ir=[0, 10, 900, 1023, 5, 0, 0, 1],
                         light=[0, 0, 20, 100, 350, 100, 20, 0], x=101.5, y=-0.25,
                         heading=359.5, speed=2.0, target=4,
                         reading=PheromoneReading(tick=123, kind="attractive",
                                                  concentration=3)))
    act = encode(Act(tick=123, robot=3, turn=-3.5, speed_step=1, retrace=0))
    batch = encode(PheromoneBatchQuery(tick=123, robots=list(range(5)),
                                       x=[float(i) * 10.5 for i in range(5)],
                                       y=[float(i) * 3.25 for i in range(5)]))
    deposit = encode(Deposit(tick=123, robot=3, seq=99, kind="attractive",
                             points=[(float(i), float(i) + 0.5) for i in range(10)]))
    dec = {name: msgspec.msgpack.Decoder(t) for name, t in
           (("sense", MSense), ("act", MAct), ("batch", MBatch), ("deposit", MDeposit))}

    def m_sense(p):
        s = dec["sense"].decode(p)
        assert finite(s.x, s.y, s.heading, s.speed)
        return s

    def m_act(p):
        a = dec["act"].decode(p)
        assert finite(a.turn)
        return a

    def m_batch(p):
        b = dec["batch"].decode(p)
        assert len(b.robots) == len(b.x) == len(b.y) and finite(sum(b.x), sum(b.y))
        return b

    def m_deposit(p):
        d = dec["deposit"].decode(p)
        assert all(finite(x, y) for x, y in d.points)
        return d

    return [("Sense", sense, Sense.from_wire, m_sense),
            ("Act", act, Act.from_wire, m_act),
            ("PheromoneBatchQuery (5 robots)", batch, PheromoneBatchQuery.from_wire, m_batch),
            ("Deposit (10 points)", deposit, Deposit.from_wire, m_deposit)]


def per_call_us(fn, payload, number=20_000, repeat=7) -> float:
    times = timeit.repeat(lambda: fn(payload), number=number, repeat=repeat)
    return statistics.median(times) / number * 1e6


def refuses(fn, payload) -> bool:
    try:
        fn(payload)
    except (ProtocolError, msgspec.ValidationError, msgspec.DecodeError, AssertionError):
        return True
    return False


def main() -> None:
    cases = ours_and_theirs()
    print(f"{'message':34s} {'ours µs':>8s} {'msgspec µs':>11s}")
    for name, payload, ours, theirs in cases:
        print(f"{name:34s} {per_call_us(ours, payload):8.2f} {per_call_us(theirs, payload):11.2f}")
    act = msgpack.unpackb(cases[1][1])
    bad = {"v 1.0": dict(act, v=1.0), "speed_step 1.0": dict(act, speed_step=1.0),
           "speed_step true": dict(act, speed_step=True), "turn NaN": dict(act, turn=math.nan),
           "events twice": dict(act, events=["monotony", "monotony"]),
           "events unknown": dict(act, events=["dance"]), "tick -1": dict(act, tick=-1)}
    print("\nrefused (ours / msgspec):")
    for name, d in bad.items():
        p = msgpack.packb(d)
        print(f"  Act with {name:18s} {refuses(Act.from_wire, p)!s:>5} / "
              f"{refuses(cases[1][3], p)!s:>5}")


if __name__ == "__main__":
    main()
