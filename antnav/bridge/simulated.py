"""A stand-in for a real robot: a kinematic Khepera-like body behind a serial-like line protocol.

The device runs in its own thread at the far end of a socket pair and answers ASCII commands,
one per line, the way a robot's firmware answers on a serial port:

    N            -> n,<8 proximity readings>
    O,<tx>,<ty>  -> o,<8 light readings towards (tx, ty)>
    P            -> p,<x>,<y>,<heading>          (the tracker)
    V            -> v,<speed>
    D,<turn>,<s> -> d                            (turn, speed step, one step forward)
    R,<steps>    -> r                            (retrace that many movements)
    Q            -> q                            (stop; the device thread ends)

:class:`SerialDriver` is the driver side: the code you would write for your robot, talking to
its port. Swap the device for a real serial port (pyserial's ``Serial`` has the same
``write``/``readline`` shape) and the bridge above it does not change.
"""

from __future__ import annotations

import math
import socket
import threading
from collections import deque

import numpy as np

from antnav.base.settings.world_config import BodyConfig
from antnav.world import sensing
from antnav.world.scenario import Pose, Scenario


class SimulatedDevice:
    """Kinematics only: the body moves unless the move would touch a wall or an obstacle."""

    def __init__(self, scenario: Scenario, start: Pose, body: BodyConfig = BodyConfig()) -> None:
        self.body = body
        self.geometry = sensing.Geometry.from_scenario(scenario)
        self.x, self.y, self.heading = start.x, start.y, start.heading
        self.speed = body.start_speed
        self.history: deque[tuple[float, float]] = deque(maxlen=body.max_retrace)

    def handle(self, line: str) -> str:
        op, *args = line.strip().split(",")
        if op == "N":
            ir = sensing.proximity(self.geometry, [self.x], [self.y], [self.heading], self.body)
            return "n," + ",".join(str(v) for v in ir[0])
        if op == "O":
            tx, ty = float(args[0]), float(args[1])
            light = sensing.light([self.x], [self.y], [self.heading], [tx], [ty], self.body)
            return "o," + ",".join(str(v) for v in light[0])
        if op == "P":
            return f"p,{self.x!r},{self.y!r},{self.heading!r}"
        if op == "V":
            return f"v,{self.speed!r}"
        if op == "D":
            self._drive(float(args[0]), int(args[1]))
            return "d"
        if op == "R":
            for _ in range(min(int(args[0]), len(self.history))):
                self.x, self.y = self.history.pop()
            return "r"
        if op == "Q":
            return "q"
        return "e,unknown command"

    def _drive(self, turn: float, step: int) -> None:
        b = self.body
        self.heading = (self.heading - max(-b.max_turn, min(b.max_turn, turn))) % 360.0
        self.speed = min(b.max_speed, max(b.min_speed, self.speed + step * b.speed_step))
        h = math.radians(self.heading)
        nx, ny = self.x + self.speed * math.cos(h), self.y + self.speed * math.sin(h)
        gap = sensing.obstacle_gaps(self.geometry, np.array([nx]), np.array([ny]), b.radius)[0]
        if gap > 0:  # a real body would push against the wall; this one just stops
            self.history.append((self.x, self.y))
            self.x, self.y = nx, ny

    def serve(self, conn: socket.socket) -> None:
        with conn, conn.makefile("rw", newline="\n") as port:
            for line in port:
                reply = self.handle(line)
                port.write(reply + "\n")
                port.flush()
                if reply == "q":
                    return


class SerialDriver:
    """The driver: speaks the robot's line protocol over its port (here, a socket pair)."""

    def __init__(self, port) -> None:
        self._port = port

    def _ask(self, command: str, answer: str) -> list[str]:
        self._port.write(command + "\n")
        self._port.flush()
        fields = self._port.readline().strip().split(",")
        if fields[0] != answer:
            raise OSError(f"robot answered {fields!r} to {command!r}")
        return fields[1:]

    def proximity(self) -> list[int]:
        return [int(v) for v in self._ask("N", "n")]

    def light(self, target: tuple[float, float]) -> list[int]:
        return [int(v) for v in self._ask(f"O,{target[0]!r},{target[1]!r}", "o")]

    def pose(self) -> tuple[float, float, float]:
        x, y, h = (float(v) for v in self._ask("P", "p"))
        return x, y, h

    def speed(self) -> float:
        return float(self._ask("V", "v")[0])

    def command(self, turn: float, speed_step: int) -> None:
        self._ask(f"D,{turn!r},{int(speed_step)}", "d")

    def retrace(self, steps: int) -> None:
        self._ask(f"R,{int(steps)}", "r")

    def close(self) -> None:
        try:
            self._ask("Q", "q")
        finally:
            self._port.close()


def simulated_robot(scenario: Scenario, start: Pose, body: BodyConfig = BodyConfig()
                    ) -> SerialDriver:
    """A simulated robot on its own thread, and the driver connected to it."""
    ours, theirs = socket.socketpair()
    device = SimulatedDevice(scenario, start, body)
    threading.Thread(target=device.serve, args=(theirs,), name="simulated-robot",
                     daemon=True).start()
    return SerialDriver(ours.makefile("rw", newline="\n"))
