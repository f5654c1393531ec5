"""MiddEval3 scenes: load one, score a disparity map on it, as ``stereopilot eval`` does.

An evaluation is three lines::

    scene = stereopilot.middlebury.load("../shared/data/middlebury/Teddy")
    disp = stereopilot.Matcher("balanced", max_disp=scene.ndisp).compute(scene.left, scene.right)
    print(stereopilot.middlebury.score(disp, scene))

The images are read and converted to grey exactly as the command line reads them (BT.601
luma of the PNGs), so a map computed here scores the same as ``stereopilot eval``'s.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Tuple, Union

import numpy as np

from . import _native

__all__ = ["Scene", "Metrics", "THRESHOLDS", "load", "score", "read_pfm", "write_pfm"]

#: The bad-pixel thresholds of :class:`Metrics`, in pixels.
THRESHOLDS = (0.5, 1.0, 2.0, 4.0)

PathLike = Union[str, "os.PathLike[str]"]


@dataclass(frozen=True)
class Scene:
    """One MiddEval3 scene (im0.png, im1.png, disp0GT.pfm, mask0nocc.png, calib.txt)."""

    name: str
    left: np.ndarray
    """Left image, uint8 HxW grey."""
    right: np.ndarray
    """Right image, uint8 HxW grey."""
    truth: np.ndarray
    """Ground-truth left disparity, float32 HxW, NaN where unknown."""
    mask: np.ndarray
    """Occlusion mask, uint8 HxW: 255 non-occluded, 128 occluded, 0 no ground truth."""
    ndisp: int
    """calib.txt's ndisp: the disparity range to search (``max_disp``)."""


@dataclass(frozen=True)
class Metrics:
    """Quality against ground truth; shares in percent (0 to 100)."""

    bad_nonocc: Tuple[float, float, float, float]
    """bad-0.5, bad-1, bad-2, bad-4 over non-occluded pixels."""
    bad_all: Tuple[float, float, float, float]
    """bad-0.5, bad-1, bad-2, bad-4 over all pixels with a ground truth."""
    avg_err: float
    """Mean absolute error over non-occluded pixels with an estimate, pixels."""
    density: float
    """Share of non-occluded pixels with an estimate."""

    def __str__(self) -> str:
        b = " ".join(f"{x:.1f}" for x in self.bad_nonocc)
        a = " ".join(f"{x:.1f}" for x in self.bad_all)
        return (
            f"nonocc bad% (0.5 1 2 4): {b} | all bad%: {a} | "
            f"avgerr {self.avg_err:.2f} | density {self.density:.1f}%"
        )


def load(path: PathLike) -> Scene:
    """Reads a MiddEval3 scene folder; a missing or malformed file raises OSError."""
    d = _native.load_scene(os.fspath(path))
    return Scene(d["name"], d["left"], d["right"], d["truth"], d["mask"], d["ndisp"])


def score(disp: np.ndarray, scene: Scene) -> Metrics:
    """Scores float32 HxW disparities (NaN or negative invalid) on ``scene``, as
    ``stereopilot eval`` does; a map of another size raises ValueError."""
    d = np.ascontiguousarray(disp, dtype=np.float32)
    m = _native.score(d, scene.truth, scene.mask)
    return Metrics(tuple(m["bad_nonocc"]), tuple(m["bad_all"]), m["avg_err"], m["density"])


def read_pfm(path: PathLike) -> np.ndarray:
    """A grey PFM (MiddEval3 convention: inf invalid) as float32 HxW, NaN invalid, top row
    first."""
    return _native.read_pfm(os.fspath(path))


def write_pfm(path: PathLike, disp: np.ndarray) -> None:
    """Writes float32 HxW disparities (NaN invalid) as ``stereopilot disparity --pfm`` does."""
    _native.write_pfm(os.fspath(path), np.ascontiguousarray(disp, dtype=np.float32))
