"""Closed-loop simulation: ``stereopilot.sim.run(world, seconds, policy)`` -> the suite row.

The same loop as ``stereopilot sim`` (``pilot::simulate`` in the Rust crates): the world
rendered by two simulated cameras at 320x240, matched (``--preset steer`` unless told), the
decision and its motor byte driving the simulated robot on simulated time. Everything in a
row but ``match_ms`` depends only on the world, the settings and the seed, so it is the
same as the command line's ``sim --json`` (and its ``--suite`` row) on any machine.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from . import _native

__all__ = ["Row", "run", "POLICIES"]

#: The policies, in the suite's order.
POLICIES = ("seed", "no-memory", "default", "oracle")


@dataclass(frozen=True)
class Row:
    """One simulation's result: a row of ``stereopilot sim --suite``."""

    world: str
    policy: str
    collisions: int
    collision_times_s: Tuple[float, ...]
    """Simulated time of each collision, seconds."""
    distance_m: float
    min_clearance_m: float
    frames: int
    seconds: float
    path_digest: str
    """FNV-1a of every pose: two runs with the same digest drove the same path."""
    match_ms: float
    """Median matching milliseconds per frame on this machine (0 for the oracle)."""


def run(
    world: str = "room",
    seconds: float = 60.0,
    policy: str = "default",
    *,
    fps: float = 15.0,
    seed: int = 0,
    preset: str = "steer",
    max_disp: int = 64,
    threads: int = 1,
) -> Row:
    """Simulates ``world`` (a bundled name such as ``room``, or a world file) for
    ``seconds`` of simulated time with ``policy`` (seed, no-memory, default or oracle), as
    ``stereopilot sim --world W --seconds S --policy P`` does. Releases the GIL while it
    runs. Bad settings raise ValueError with the command line's message."""
    r = _native.sim_run(world, float(seconds), policy, float(fps), int(seed), preset,
                        int(max_disp), int(threads))
    return Row(
        world=r["world"],
        policy=r["policy"],
        collisions=r["collisions"],
        collision_times_s=tuple(r["collision_times_s"]),
        distance_m=r["distance_m"],
        min_clearance_m=r["min_clearance_m"],
        frames=r["frames"],
        seconds=r["seconds"],
        path_digest=r["path_digest"],
        match_ms=r["match_ms"],
    )
