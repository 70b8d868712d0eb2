"""The viewer's numbers: how often it draws, polls and keeps. None of them touches a run."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ViewerConfig:
    # chosen: frames a second sent to each page; smooth to the eye, a few KB each.
    frame_hz: float = 20.0
    # chosen: pheromone/field polls a second while the world runs. One poll costs the store
    # about a millisecond, so 4 a second is under 0.5 % of its time.
    field_hz: float = 4.0
    # chosen: points kept for the plot; when full, every other one is dropped.
    series_points: int = 400
    # chosen: lines of the attach/leave/pause log shown on the page.
    log_lines: int = 30
    # chosen: explicit timeout of every query (docs/ZENOH.md: every wait is bounded).
    query_timeout_s: float = 2.0
    # chosen: how long one attempt to reach the world lasts before the page says so again.
    connect_timeout_s: float = 2.0
    # chosen: after "finished", how long to keep taking messages still in flight.
    finish_grace_s: float = 0.5
