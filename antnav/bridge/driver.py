"""The interface a hardware driver implements: this is where your robot's code goes."""

from __future__ import annotations

from typing import Protocol


class Driver(Protocol):
    """One physical robot: its sensors, its motors and the tracker that knows its pose.

    Readings follow docs/PROTOCOL.md: 8 proximity values 0..1023 (0 left, 2-3 front, 5 right,
    6-7 rear) and 8 light values 0..500 towards the robot's current target. Angles are degrees;
    a turn is + clockwise; the pose is in d.u. in the arena frame, heading counter-clockwise
    from +x.
    """

    def proximity(self) -> list[int]:
        """Read the 8 IR proximity sensors."""

    def light(self, target: tuple[float, float]) -> list[int]:
        """Read the 8 light sensors. A real robot's sensors see its lamp; ``target`` is there
        for drivers that synthesise the reading from the tracker."""

    def pose(self) -> tuple[float, float, float]:
        """(x, y, heading) from the tracker (overhead camera, motion capture, odometry)."""

    def speed(self) -> float:
        """Current forward speed, d.u. per step."""

    def command(self, turn: float, speed_step: int) -> None:
        """Turn by ``turn`` degrees (+ clockwise), change speed by one step, move one step."""

    def retrace(self, steps: int) -> None:
        """Drive the last ``steps`` movements backwards (after a collision)."""

    def close(self) -> None:
        """Stop the motors and release the hardware."""
