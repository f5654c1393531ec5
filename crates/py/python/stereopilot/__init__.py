"""stereopilot: fast classical stereo matching for CPUs, from Python.

The matcher is stereopilot's Rust matcher (dense block matching, grid, semi-global), the same
code and the same settings as the ``stereopilot`` command line::

    import cv2, stereopilot
    left = cv2.imread("im0.png", cv2.IMREAD_GRAYSCALE)
    right = cv2.imread("im1.png", cv2.IMREAD_GRAYSCALE)
    m = stereopilot.Matcher("balanced", max_disp=64)
    disp = m.compute(left, right)            # float32 HxW, NaN where invalid

Modules: :mod:`stereopilot.cv` (``StereoBM_create`` / ``StereoSGBM_create`` shapes with
OpenCV's int16 output), :mod:`stereopilot.middlebury` (load and score MiddEval3 scenes),
:mod:`stereopilot.bench` (``python -m stereopilot.bench``: against OpenCV).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from . import _native, cv, middlebury, sim
from ._native import DEVICES, PRESETS, VECTOR_UNIT, DeviceUnavailable, Matcher

__all__ = [
    "Matcher",
    "DeviceUnavailable",
    "DEVICES",
    "Decision",
    "Region",
    "decide",
    "encode",
    "PRESETS",
    "VECTOR_UNIT",
]


@dataclass(frozen=True)
class Region:
    """What one column region of the map holds (left to right)."""

    columns: Tuple[int, int]
    """The region's columns, ``start, end``."""
    pixels: int
    """Pixels in the region (columns times rows used)."""
    valid_share: float
    """Share of the pixels with a valid disparity."""
    close_share: float
    """Share of the pixels that are close (beyond the close fraction of max_disp)."""
    nearest: Optional[float]
    """The largest valid disparity; None when none is valid."""
    near: Optional[float]
    """Robust nearness: the k-th largest valid disparity (see the avoid crate)."""
    close: bool
    """Whether the region counts as close."""


@dataclass(frozen=True)
class Decision:
    """One steering decision, as ``stereopilot decide --json`` gives it."""

    decision: str
    """``forward``, ``left``, ``right`` or ``stop``."""
    byte: int
    """The motor byte of the speeds, in the order asked for."""
    speeds: Tuple[int, int]
    """Left and right wheel speeds, -8 to 7."""
    regions: Tuple[Region, ...]
    """The regions' statistics, left to right."""


def decide(
    disparity: np.ndarray,
    max_disp: float,
    policy: str = "default",
    *,
    close: float = 0.8,
    rows: Tuple[float, float] = (0.0, 1.0),
    when_blind: str = "turn",
    order: str = "left-right",
) -> Decision:
    """Decides how to steer on one disparity map, as ``stereopilot decide`` does.

    ``disparity`` is HxW (NaN or negative where invalid; converted to float32), ``max_disp``
    the end of the matcher's range. ``policy`` is ``default`` or ``seed``; ``close``,
    ``rows`` (fractions of the height, top to bottom), ``when_blind`` (``turn`` or ``stop``)
    and ``order`` (``left-right`` or ``right-left``) are ``decide``'s flags. One call is one
    fresh decider: no hysteresis carries over between calls. Bad values raise ValueError.
    """
    d = np.ascontiguousarray(disparity, dtype=np.float32)
    r = _native.decide(d, float(max_disp), policy, close, tuple(rows), when_blind, order)
    regions = tuple(
        Region(
            columns=tuple(g["columns"]),
            pixels=g["pixels"],
            valid_share=g["valid_share"],
            close_share=g["close_share"],
            nearest=g["nearest"],
            near=g["near"],
            close=g["close"],
        )
        for g in r["regions"]
    )
    return Decision(r["decision"], r["byte"], (r["left"], r["right"]), regions)


def encode(left_speed: int, right_speed: int, order: str = "left-right") -> int:
    """The motor byte for two wheel speeds (-8 to 7), as ``stereopilot motor`` sends it.

    ``order`` says which nibble drives which motor: ``left-right`` (upper nibble left) or
    ``right-left``. A speed out of range or an unknown order raises ValueError.
    """
    return _native.encode(int(left_speed), int(right_speed), order)
