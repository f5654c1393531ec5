#!/usr/bin/env python3
"""OpenCV StereoBM and StereoSGBM beside stereopilot, same scenes, same metric.

Runs OpenCV StereoBM (window 9, defaults otherwise) and StereoSGBM (window 5, P1 = 8*w*w,
P2 = 32*w*w) with cv2.setNumThreads(1) on MiddEval3 scene folders, scores them like
`stereopilot eval` (bad-T on non-occluded pixels, an invalid disparity counting as bad) and
prints one table with the stereopilot methods given by --method (each a string of
`stereopilot eval` flags).

    python3 -m venv .venv && .venv/bin/pip install "opencv-python-headless<5" numpy
    .venv/bin/python tools/compare_opencv.py ../shared/data/middlebury/*/ \\
        --method "--cost sad --window 9" --method "--cost ssd --window 9"
"""
import argparse
import json
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from reference_sad import grey, read_pfm  # noqa: E402


def score(disp, gt, mask):
    evaluated = (mask == 255) & np.isfinite(gt)
    err = np.where(disp >= 0, np.abs(disp - gt), np.inf)[evaluated]
    return {
        "bad": [100.0 * np.mean(err > t) for t in (0.5, 1.0, 2.0, 4.0)],
        "density": 100.0 * np.mean(np.isfinite(err)),
    }


def opencv_methods(ndisp):
    nd = (ndisp + 15) // 16 * 16  # OpenCV wants a multiple of 16
    bm = cv2.StereoBM_create(numDisparities=nd, blockSize=9)
    w = 5
    sgbm = cv2.StereoSGBM_create(minDisparity=0, numDisparities=nd, blockSize=w, P1=8 * w * w, P2=32 * w * w)
    return [("OpenCV StereoBM 9x9", bm), ("OpenCV StereoSGBM 5x5", sgbm)]


def timed(fn, repeat):
    fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1e3)
    times.sort()
    return times[len(times) // 2], times[0]


def bench(args):
    """Median and minimum milliseconds per frame, one thread, and stereopilot/OpenCV ratios."""
    w, h = (int(v) for v in args.size.split("x"))
    scene = args.scenes[0]
    left, right = (cv2.resize(grey(scene / f).astype(np.uint8), (w, h), interpolation=cv2.INTER_AREA)
                   for f in ("im0.png", "im1.png"))
    nd = args.ndisp
    rows = []
    bm = cv2.StereoBM_create(numDisparities=nd, blockSize=9)
    sgbm = cv2.StereoSGBM_create(minDisparity=0, numDisparities=nd, blockSize=5, P1=8 * 25, P2=32 * 25)
    opencv = {"StereoBM": timed(lambda: bm.compute(left, right), args.repeat),
              "StereoSGBM": timed(lambda: sgbm.compute(left, right), args.repeat)}
    with tempfile.TemporaryDirectory() as tmp:
        lp, rp = Path(tmp) / "l.png", Path(tmp) / "r.png"
        cv2.imwrite(str(lp), left)
        cv2.imwrite(str(rp), right)
        for flags, versus in args.method and [(m, "StereoBM") for m in args.method] or DEFAULT_BENCH:
            out = Path(tmp) / "b.json"
            cmd = [args.stereopilot, "bench", str(lp), str(rp), "--max-disp", str(nd), "--repeat", str(args.repeat),
                   *shlex.split(flags), "--json", str(out)]
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            r = json.loads(out.read_text())
            rows.append((flags, r["method"], r["median_ms"], r["min_ms"], versus))
    print(f"{scene.name} scaled to {w}x{h}, {nd} disparities, one thread, median (min) ms per frame")
    for name, (med, mn) in opencv.items():
        print(f"{'OpenCV ' + name:<46} {med:8.3f} ({mn:.3f})")
    for flags, method, med, mn, versus in rows:
        ratio = med / opencv[versus][0]
        print(f"{flags:<46} {med:8.3f} ({mn:.3f})  {ratio:5.2f}x {versus}   [{method}]")
    return 0


# (stereopilot bench flags, the OpenCV matcher it is compared with)
DEFAULT_BENCH = [
    ("--cost sad --window 9", "StereoBM"),
    ("--cost sad --window 5", "StereoBM"),
    ("--cost sad --window 21", "StereoBM"),
    ("--cost census --census 5x5 --window 9", "StereoBM"),
    ("--cost census --window 9", "StereoBM"),
    ("--mode grid --cost sad --window 9", "StereoBM"),
    ("--preset fast", "StereoBM"),
    ("--preset balanced", "StereoBM"),
    ("--mode sgm --window 1 --paths 4", "StereoSGBM"),
    ("--preset quality", "StereoSGBM"),
]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="+", type=Path)
    ap.add_argument("--method", action="append", default=[], help="stereopilot eval flags, e.g. '--cost sad --window 9'")
    ap.add_argument("--stereopilot", default="target/release/stereopilot", help="the stereopilot binary")
    ap.add_argument("--bench", action="store_true", help="time both on the first scene scaled to --size instead of scoring")
    ap.add_argument("--size", default="320x240", help="WxH for --bench")
    ap.add_argument("--ndisp", type=int, default=64, help="disparities for --bench")
    ap.add_argument("--repeat", type=int, default=30, help="frames timed per method for --bench")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    if args.bench:
        return bench(args)
    rows = {}
    for scene in args.scenes:
        ndisp = int(dict(l.split("=", 1) for l in (scene / "calib.txt").read_text().split())["ndisp"])
        left, right = (grey(scene / f).astype(np.uint8) for f in ("im0.png", "im1.png"))
        gt = read_pfm(scene / "disp0GT.pfm")
        mask = cv2.imread(str(scene / "mask0nocc.png"), cv2.IMREAD_GRAYSCALE)
        for name, matcher in opencv_methods(ndisp):
            t = time.perf_counter()
            raw = matcher.compute(left, right)
            ms = (time.perf_counter() - t) * 1e3
            disp = np.where(raw >= 0, raw.astype(np.float64) / 16.0, -1.0)
            disp[disp >= ndisp] = -1.0
            s = score(disp, gt, mask)
            s["ms"] = ms
            rows.setdefault(name, []).append(s)
    for flags in args.method:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "r.json"
            cmd = [args.stereopilot, "eval", *map(str, args.scenes), *shlex.split(flags), "--json", str(out)]
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            r = json.loads(out.read_text())
        rows["stereopilot " + r["method"]] = [
            {"bad": s["bad_nonocc"], "density": s["density"], "ms": s["ms"]} for s in r["scenes"]
        ]
    print(f"mean over {len(args.scenes)} scenes, non-occluded pixels, invalid = bad, one thread")
    print(f"{'method':<60} {'bad-0.5':>7} {'bad-1':>6} {'bad-2':>6} {'bad-4':>6} {'dens%':>6} {'ms':>8}")
    for name, rs in rows.items():
        bad = np.mean([r["bad"] for r in rs], axis=0)
        dens = np.mean([r["density"] for r in rs])
        ms = np.mean([r["ms"] for r in rs])
        print(f"{name:<60} {bad[0]:7.1f} {bad[1]:6.1f} {bad[2]:6.1f} {bad[3]:6.1f} {dens:6.1f} {ms:8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
