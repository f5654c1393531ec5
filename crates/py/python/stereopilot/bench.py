"""``python -m stereopilot.bench``: stereopilot's Matcher against cv2.StereoBM / StereoSGBM.

Both run on the same arrays in one process, one thread each (``cv2.setNumThreads(1)``,
``Matcher(threads=1)``), at 320x240 and 640x480, 64 disparities; each line is the median
(and minimum) milliseconds per frame over ``--repeat`` frames after a warm-up. The pair is
a Middlebury scene (``--scene DIR``, scaled with INTER_AREA) or, without one, a synthetic
textured slanted plane. The call overhead is measured apart: ``Matcher._checks`` runs
exactly ``compute``'s Python call and array checks without matching, and is stated as a
share of a QVGA dense SAD 9x9 frame.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Callable, List, Optional, Tuple

import numpy as np

from . import VECTOR_UNIT, Matcher

SIZES = ((320, 240), (640, 480))


def _synthetic(w: int, h: int) -> Tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(7)
    wide = w + 64
    tex = rng.integers(0, 256, size=(h, wide)).astype(np.float32)
    # Smooth a little so that sub-pixel shifts interpolate.
    tex = (tex + np.roll(tex, 1, 1) + np.roll(tex, 1, 0)) / 3
    xs = np.arange(w, dtype=np.float32)
    left = np.empty((h, w), np.float32)
    right = np.empty((h, w), np.float32)
    for y in range(h):
        d = 8 + 40 * y / h  # a floor-like slant: 8 px at the top, 48 at the bottom
        left[y] = np.interp(xs + 32, np.arange(wide), tex[y])
        right[y] = np.interp(xs + 32 + d, np.arange(wide), tex[y])
    return left.astype(np.uint8), right.astype(np.uint8)


def _pair(scene: Optional[str], w: int, h: int) -> Tuple[np.ndarray, np.ndarray]:
    if scene is None:
        return _synthetic(w, h)
    from . import middlebury
    import cv2

    s = middlebury.load(scene)
    return tuple(  # type: ignore[return-value]
        cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA) for img in (s.left, s.right)
    )


def _time(f: Callable[[], object], repeat: int) -> Tuple[float, float]:
    for _ in range(max(2, repeat // 10)):
        f()
    ms: List[float] = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        ms.append((time.perf_counter() - t) * 1e3)
    return statistics.median(ms), min(ms)


def main(argv: Optional[List[str]] = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m stereopilot.bench", description=__doc__)
    ap.add_argument("--scene", help="a MiddEval3 scene folder (default: synthetic pair)")
    ap.add_argument("--repeat", type=int, default=30, help="timed frames per line (30)")
    a = ap.parse_args(argv)
    import cv2

    cv2.setNumThreads(1)
    print(f"stereopilot: {VECTOR_UNIT}; OpenCV {cv2.__version__}, cv2.setNumThreads(1)")
    print(f"pair: {a.scene or 'synthetic slanted plane'}; 64 disparities, one thread each")
    print()
    print(f"| method | {' | '.join(f'{w}x{h} ms' for w, h in SIZES)} |")
    print(f"|---|{'---|' * len(SIZES)}")
    ours = [
        ("stereopilot dense SAD 9x9", dict(preset=None, cost="sad", window=9)),
        ("stereopilot grid (preset fast)", dict(preset="fast")),
        ("stereopilot preset balanced", dict(preset="balanced")),
        ("stereopilot SGM 4 paths", dict(preset=None, mode="sgm", window=1, paths=4)),
        ("stereopilot preset quality", dict(preset="quality")),
    ]
    pairs = {s: _pair(a.scene, *s) for s in SIZES}
    rows: List[Tuple[str, List[str]]] = []
    bm = cv2.StereoBM_create(numDisparities=64, blockSize=9)
    sgbm = cv2.StereoSGBM_create(0, 64, 3, 8 * 9, 32 * 9, mode=cv2.STEREO_SGBM_MODE_SGBM)
    for name, f in (("cv2.StereoBM 9x9", bm.compute), ("cv2.StereoSGBM 3x3", sgbm.compute)):
        cells = []
        for s in SIZES:
            l, r = pairs[s]
            med, lo = _time(lambda: f(l, r), a.repeat)
            cells.append(f"{med:.3f} ({lo:.3f})")
        rows.append((name, cells))
    for name, kw in ours:
        cells = []
        for w, h in SIZES:
            l, r = pairs[(w, h)]
            m = Matcher(max_disp=64, threads=1, **kw)
            out = np.empty((h, w), np.float32)
            med, lo = _time(lambda: m.compute(l, r, out=out), a.repeat)
            cells.append(f"{med:.3f} ({lo:.3f})")
        rows.append((name, cells))
    for name, cells in rows:
        print(f"| {name} | {' | '.join(cells)} |")
    # The call overhead: compute's Python call and array checks alone, against a whole
    # QVGA dense SAD frame (the fastest dense method, so the largest share).
    l, r = pairs[SIZES[0]]
    m = Matcher(preset=None, cost="sad", window=9, max_disp=64)
    out = np.empty(l.shape, np.float32)
    frame, _ = _time(lambda: m.compute(l, r, out=out), max(a.repeat, 30))
    calls = 2000
    checks = []
    for _ in range(5):
        t = time.perf_counter()
        for _ in range(calls):
            m._checks(l, r, out)
        checks.append((time.perf_counter() - t) / calls * 1e3)
    over = statistics.median(checks)
    alloc, _ = _time(lambda: m.compute(l, r), max(a.repeat, 30))
    print()
    print(
        f"call overhead (Python call + array checks, Matcher._checks): {over * 1e3:.2f} us "
        f"= {100 * over / frame:.2f}% of a QVGA dense SAD 9x9 frame ({frame:.3f} ms with out=; "
        f"{alloc:.3f} ms allocating the result)"
    )


if __name__ == "__main__":
    main()
