#!/usr/bin/env python3
"""A straightforward dense SAD reference in numpy, independent of stereopilot's code.

It cross-checks `stereopilot eval` (same conventions: BT.601 grey, winner-take-all with ties
to the smallest disparity, windows clipped to the image, search clamped near the left edge and
the leftmost `radius + min` columns invalid) and shows what two other border rules score.

    .venv/bin/python tools/reference_sad.py ../shared/data/middlebury/*/ --window 9
"""
import argparse
import sys
from pathlib import Path

import cv2
import numpy as np


def read_pfm(path):
    with open(path, "rb") as f:
        data = f.read()
    parts = data.split(maxsplit=4)
    w, h, scale = int(parts[1]), int(parts[2]), float(parts[3])
    header_len = len(b" ".join(parts[:4])) + 1
    arr = np.frombuffer(data[header_len:header_len + 4 * w * h], dtype="<f4" if scale < 0 else ">f4")
    return np.flipud(arr.reshape(h, w)).astype(np.float64)


def grey(path):
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    b, g, r = (bgr[..., i].astype(np.uint32) for i in range(3))
    return ((19595 * r + 38470 * g + 7471 * b + 32768) >> 16).astype(np.int32)


def sad(left, right, ndisp, window, border):
    h, w = left.shape
    r = window // 2
    best = np.full((h, w), np.inf)
    disp = np.full((h, w), -1.0)
    for d in range(ndisp):
        cost = np.zeros((h, w), np.float64)
        if d > 0:
            cost[:, d:] = np.abs(left[:, d:] - right[:, :-d])
        else:
            cost[:] = np.abs(left - right)
        # Box sum over the window (replicated borders; the invalid border is cut below).
        border_type = cv2.BORDER_REPLICATE if border == "replicate" else cv2.BORDER_CONSTANT
        agg = cv2.boxFilter(cost, -1, (window, window), normalize=False, borderType=border_type)
        ok = np.zeros((h, w), bool)
        ok[:, d + r:] = True  # the right window stays inside the right image
        if border == "replicate":
            ok[:, d:] = True
        better = ok & (agg < best)
        best[better] = agg[better]
        disp[better] = d
    if border == "invalid":
        disp[:r, :] = -1
        disp[h - r:, :] = -1
        disp[:, :r] = -1
        disp[:, w - r:] = -1
    return disp


def bad2(disp, gt, mask):
    evaluated = (mask == 255) & np.isfinite(gt)
    err = np.where(disp >= 0, np.abs(disp - gt), np.inf)
    return 100.0 * np.mean(err[evaluated] > 2.0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="+", type=Path)
    ap.add_argument("--window", type=int, default=9)
    args = ap.parse_args()
    rows = []
    for scene in args.scenes:
        ndisp = int(dict(l.split("=", 1) for l in (scene / "calib.txt").read_text().split())["ndisp"])
        left, right = grey(scene / "im0.png"), grey(scene / "im1.png")
        gt = read_pfm(scene / "disp0GT.pfm")
        mask = cv2.imread(str(scene / "mask0nocc.png"), cv2.IMREAD_GRAYSCALE)
        row = [bad2(sad(left, right, ndisp, args.window, b), gt, mask) for b in ("invalid", "clipped", "replicate")]
        rows.append(row)
        print(f"{scene.name:<12} bad-2 nonocc: clipped (stereopilot) {row[1]:5.1f}  invalid borders {row[0]:5.1f}  replicated {row[2]:5.1f}")
    m = np.mean(rows, axis=0)
    print(f"{'mean':<12} bad-2 nonocc: clipped (stereopilot) {m[1]:5.1f}  invalid borders {m[0]:5.1f}  replicated {m[2]:5.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
