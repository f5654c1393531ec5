"""OpenCV-shaped wrappers: ``StereoBM_create`` and ``StereoSGBM_create`` on stereopilot's matcher.

For code written against ``cv2.StereoBM`` / ``cv2.StereoSGBM``: the same factory names,
arguments, setters and output format (``compute()`` returns int16 disparities times 16,
``(minDisparity - 1) * 16`` where invalid), with stereopilot's matcher underneath. The
settings are mapped, not emulated; the maps are stereopilot's, not OpenCV's:

============================  =============================================================
OpenCV                        stereopilot (command-line flag)
============================  =============================================================
StereoBM                      ``--cost sad --prefilter xsobel --subpixel parabola``
StereoSGBM                    ``--mode sgm --cost sad --prefilter xsobel --subpixel parabola``
numDisparities, minDisparity  ``--min-disp minDisparity --max-disp minDisparity+numDisparities``
blockSize                     ``--window blockSize``
uniquenessRatio               ``--uniqueness`` (percent, the same idea)
disp12MaxDiff                 ``--lr-check`` (negative: off)
speckleWindowSize, Range      ``--speckle-size``, ``--speckle-range`` (pixels)
P1, P2 (SGBM)                 ``--p1 round(P1 / blockSize^2) --p2 round(P2 / blockSize^2)``;
                              0 keeps stereopilot's (10, 120); P2 at least P1 + 1
mode (SGBM)                   MODE_HH: ``--paths 8``; MODE_SGBM, MODE_SGBM_3WAY, MODE_HH4:
                              ``--paths 4``
textureThreshold (BM)         not mapped (OpenCV sums prefiltered gradients; see ``--texture``)
preFilterCap, preFilterSize   not mapped (stereopilot's x-Sobel is fixed)
============================  =============================================================

What differs: stereopilot's costs are its own (SAD on the x-Sobel image, not OpenCV's
prefilter and Birchfield-Tomasi cost), its SGM costs are normalised to 0..63 per window
(hence the P1/P2 scaling), sub-pixel disparities are rounded to 1/16 from a parabola fit,
and the left-most ``minDisparity + blockSize // 2`` columns are invalid as in OpenCV. Values
are validated when set (a bad one raises ValueError then, not at ``compute``). Colour input
(HxWx3) is taken as BGR, as ``cv2.imread`` gives it, and matched as BT.601 luma.
"""

from __future__ import annotations

from typing import Dict, List, Optional, Union

import numpy as np

from ._native import Matcher

__all__ = [
    "StereoBM",
    "StereoSGBM",
    "StereoBM_create",
    "StereoSGBM_create",
    "MODE_SGBM",
    "MODE_HH",
    "MODE_SGBM_3WAY",
    "MODE_HH4",
    "to_fixed16",
]

#: ``cv2.StereoSGBM_MODE_*`` values, for code that passes them.
MODE_SGBM = 0
MODE_HH = 1
MODE_SGBM_3WAY = 2
MODE_HH4 = 3

#: OpenCV's sub-pixel scale: int16 disparities are pixels times 16 (``DISP_SCALE``).
DISP_SCALE = 16


def to_fixed16(disp: np.ndarray, min_disparity: int = 0) -> np.ndarray:
    """float32 disparities (NaN invalid) as OpenCV's int16 format: pixels times 16, rounded,
    ``(min_disparity - 1) * 16`` where invalid."""
    scaled = np.floor(disp * DISP_SCALE + 0.5)
    invalid = (min_disparity - 1) * DISP_SCALE
    return np.where(np.isnan(disp), invalid, scaled).astype(np.int16)


class _Stereo:
    """What both wrappers share: settings kept as OpenCV names, a stereopilot Matcher
    rebuilt (and so validated) whenever one changes."""

    _names: List[str] = []

    def __init__(self, **settings: int) -> None:
        self._s: Dict[str, int] = dict(settings)
        self._rebuild()

    # -- the mapping ------------------------------------------------------------------------
    def overrides(self) -> Dict[str, Union[int, float, str, None]]:
        """The stereopilot Matcher keywords these settings map to."""
        raise NotImplementedError

    def cli_flags(self) -> List[str]:
        """The same settings as ``stereopilot`` command-line flags."""
        flags: List[str] = []
        for k, v in self.overrides().items():
            if v is None:
                continue
            flags += ["--" + k.replace("_", "-"), str(v)]
        return flags

    def _rebuild(self) -> None:
        self._m = Matcher(preset=None, **self.overrides())
        self._out: Optional[np.ndarray] = None

    def _set(self, name: str, value: int) -> None:
        old = self._s[name]
        self._s[name] = int(value)
        try:
            self._rebuild()
        except Exception:
            self._s[name] = old
            raise

    @property
    def matcher(self) -> Matcher:
        """The stereopilot Matcher underneath."""
        return self._m

    def compute(
        self, left: np.ndarray, right: np.ndarray, disparity: Optional[np.ndarray] = None
    ) -> np.ndarray:
        """Matches a pair (uint8 HxW, or HxWx3 BGR) into int16 disparities x16, invalid
        ``(minDisparity - 1) * 16``; ``disparity`` (int16 HxW), where given, is filled."""
        color = "bgr" if np.ndim(left) == 3 else None
        shape = np.shape(left)[:2]
        if self._out is None or self._out.shape != shape:
            self._out = np.empty(shape, np.float32)
        d = self._m.compute(left, right, out=self._out, color=color)
        fixed = to_fixed16(d, self._s["minDisparity"])
        if disparity is not None:
            if disparity.shape != fixed.shape or disparity.dtype != np.int16:
                raise ValueError(
                    f"disparity: expected an int16 array of shape {fixed.shape}, "
                    f"got {disparity.dtype} {disparity.shape}"
                )
            disparity[...] = fixed
            return disparity
        return fixed

    # -- OpenCV's getters and setters ---------------------------------------------------------
    def getMinDisparity(self) -> int:
        return self._s["minDisparity"]

    def setMinDisparity(self, v: int) -> None:
        self._set("minDisparity", v)

    def getNumDisparities(self) -> int:
        return self._s["numDisparities"]

    def setNumDisparities(self, v: int) -> None:
        self._set("numDisparities", v)

    def getBlockSize(self) -> int:
        return self._s["blockSize"]

    def setBlockSize(self, v: int) -> None:
        self._set("blockSize", v)

    def getDisp12MaxDiff(self) -> int:
        return self._s["disp12MaxDiff"]

    def setDisp12MaxDiff(self, v: int) -> None:
        self._set("disp12MaxDiff", v)

    def getUniquenessRatio(self) -> int:
        return self._s["uniquenessRatio"]

    def setUniquenessRatio(self, v: int) -> None:
        self._set("uniquenessRatio", v)

    def getSpeckleWindowSize(self) -> int:
        return self._s["speckleWindowSize"]

    def setSpeckleWindowSize(self, v: int) -> None:
        self._set("speckleWindowSize", v)

    def getSpeckleRange(self) -> int:
        return self._s["speckleRange"]

    def setSpeckleRange(self, v: int) -> None:
        self._set("speckleRange", v)

    def _common(self) -> Dict[str, Union[int, float, str, None]]:
        s = self._s
        if s["numDisparities"] <= 0:
            raise ValueError(f"numDisparities {s['numDisparities']}: must be positive")
        if s["minDisparity"] < 0:
            raise ValueError(
                f"minDisparity {s['minDisparity']}: stereopilot searches disparities >= 0"
            )
        return {
            "cost": "sad",
            "prefilter": "xsobel",
            "window": s["blockSize"],
            "min_disp": s["minDisparity"],
            "max_disp": s["minDisparity"] + s["numDisparities"],
            "uniqueness": s["uniquenessRatio"],
            "subpixel": "parabola",
            "lr_check": s["disp12MaxDiff"] if s["disp12MaxDiff"] >= 0 else None,
            "speckle_size": s["speckleWindowSize"] if s["speckleWindowSize"] > 0 else None,
            "speckle_range": s["speckleRange"] if s["speckleWindowSize"] > 0 else None,
        }

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v}" for k, v in self._s.items())
        return f"stereopilot.cv.{type(self).__name__}({args}) -> {self._m.method}"


class StereoBM(_Stereo):
    """``cv2.StereoBM`` on stereopilot's dense SAD matcher (see the module for the mapping)."""

    def overrides(self) -> Dict[str, Union[int, float, str, None]]:
        return self._common()


class StereoSGBM(_Stereo):
    """``cv2.StereoSGBM`` on stereopilot's SGM (see the module for the mapping)."""

    def overrides(self) -> Dict[str, Union[int, float, str, None]]:
        s = self._s
        o = self._common()
        n2 = s["blockSize"] ** 2
        p1 = round(s["P1"] / n2) if s["P1"] > 0 else 10
        p2 = round(s["P2"] / n2) if s["P2"] > 0 else 120
        modes = {MODE_HH: 8, MODE_SGBM: 4, MODE_SGBM_3WAY: 4, MODE_HH4: 4}
        if s["mode"] not in modes:
            raise ValueError(
                f"mode {s['mode']}: expected MODE_SGBM (0), MODE_HH (1), "
                "MODE_SGBM_3WAY (2) or MODE_HH4 (3)"
            )
        o.update(mode="sgm", p1=max(p1, 1), p2=max(p2, max(p1, 1) + 1), paths=modes[s["mode"]])
        return o

    def getP1(self) -> int:
        return self._s["P1"]

    def setP1(self, v: int) -> None:
        self._set("P1", v)

    def getP2(self) -> int:
        return self._s["P2"]

    def setP2(self, v: int) -> None:
        self._set("P2", v)

    def getMode(self) -> int:
        return self._s["mode"]

    def setMode(self, v: int) -> None:
        self._set("mode", v)


def StereoBM_create(numDisparities: int = 0, blockSize: int = 21) -> StereoBM:
    """As ``cv2.StereoBM_create``: OpenCV's defaults (numDisparities 0 means 64 here, as
    OpenCV's 0 means "the default"; uniquenessRatio 15, speckles off, LR check off)."""
    return StereoBM(
        minDisparity=0,
        numDisparities=numDisparities if numDisparities != 0 else 64,
        blockSize=blockSize,
        disp12MaxDiff=-1,
        uniquenessRatio=15,
        speckleWindowSize=0,
        speckleRange=0,
    )


def StereoSGBM_create(
    minDisparity: int = 0,
    numDisparities: int = 16,
    blockSize: int = 3,
    P1: int = 0,
    P2: int = 0,
    disp12MaxDiff: int = 0,
    preFilterCap: int = 0,
    uniquenessRatio: int = 0,
    speckleWindowSize: int = 0,
    speckleRange: int = 0,
    mode: int = MODE_SGBM,
) -> StereoSGBM:
    """As ``cv2.StereoSGBM_create``, with OpenCV's defaults and argument order;
    ``preFilterCap`` is accepted and ignored."""
    del preFilterCap
    return StereoSGBM(
        minDisparity=minDisparity,
        numDisparities=numDisparities,
        blockSize=blockSize,
        P1=P1,
        P2=P2,
        disp12MaxDiff=disp12MaxDiff,
        uniquenessRatio=uniquenessRatio,
        speckleWindowSize=speckleWindowSize,
        speckleRange=speckleRange,
        mode=mode,
    )
