#!/usr/bin/env python3
"""Stereo calibration from chessboard pairs, written as OpenCV FileStorage YAML.

Reads pairs from a stereopilot recording (frames.csv + pairs/), a folder of left/*.png and
right/*.png matched by name, or pairs/NNNNNN-left.png + pairs/NNNNNN-right.png; finds the
chessboard's inner corners in both views, calibrates each camera, then the pair (intrinsics
fixed), rectifies (cv2.stereoRectify defaults: CALIB_ZERO_DISPARITY, alpha -1) and writes
K1 D1 K2 D2 R T E F R1 R2 P1 P2 Q image_width image_height rms, which `stereopilot run
--calib FILE` reads. It prints the RMS reprojection error; below about 0.5 px is good.

    .venv/bin/python tools/calibrate.py recordings/board --board 9x6 --square 0.025 --out calib.yaml

--board counts inner corners (a 10x7-square board has 9x6); --square is the side of one
square in the unit you want the baseline in (metres here).
"""
import argparse
import csv
import sys
from pathlib import Path

import cv2
import numpy as np


def find_pairs(folder: Path):
    """(left, right) image paths in order, from any of the three layouts."""
    frames = folder / "frames.csv"
    if frames.is_file():
        with frames.open(newline="") as f:
            return [(folder / row["left"], folder / row["right"]) for row in csv.DictReader(f)]
    if (folder / "left").is_dir() and (folder / "right").is_dir():
        left = {p.name: p for p in (folder / "left").glob("*.png")}
        right = {p.name: p for p in (folder / "right").glob("*.png")}
        missing = sorted(set(left) ^ set(right))
        if missing:
            raise SystemExit(f"error: {missing[0]} is in only one of left/ and right/")
        return [(left[n], right[n]) for n in sorted(left)]
    lefts = sorted((folder / "pairs").glob("*-left.png"))
    if lefts:
        return [(p, p.with_name(p.name.replace("-left.png", "-right.png"))) for p in lefts]
    raise SystemExit(f"error: {folder} has no frames.csv, no left/ + right/, and no pairs/*-left.png")


def board_points(cols, rows, square):
    obj = np.zeros((rows * cols, 3), np.float32)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    return obj


def corners(grey, cols, rows):
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    ok, found = cv2.findChessboardCorners(grey, (cols, rows), flags=flags)
    if not ok:
        return None
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)
    return cv2.cornerSubPix(grey, found, (5, 5), (-1, -1), criteria)


def calibrate(folder, cols, rows, square, min_views=8, log=print):
    pairs = find_pairs(folder)
    if not pairs:
        raise SystemExit(f"error: {folder} holds no image pairs")
    obj = board_points(cols, rows, square)
    objs, left_pts, right_pts = [], [], []
    size = None
    for lp, rp in pairs:
        left = cv2.imread(str(lp), cv2.IMREAD_GRAYSCALE)
        right = cv2.imread(str(rp), cv2.IMREAD_GRAYSCALE)
        if left is None or right is None:
            raise SystemExit(f"error: cannot read {lp if left is None else rp}")
        if left.shape != right.shape:
            raise SystemExit(f"error: {lp} is {left.shape[::-1]} but {rp} is {right.shape[::-1]}")
        if size is None:
            size = left.shape[::-1]
        elif left.shape[::-1] != size:
            raise SystemExit(f"error: {lp} is {left.shape[::-1]}, earlier images are {size}")
        cl, cr = corners(left, cols, rows), corners(right, cols, rows)
        if cl is None or cr is None:
            log(f"  {lp.name}: board not found in {'left' if cl is None else 'right'} view, skipped")
            continue
        objs.append(obj)
        left_pts.append(cl)
        right_pts.append(cr)
    if len(objs) < min_views:
        raise SystemExit(
            f"error: the board was found in both views of only {len(objs)} of {len(pairs)} pairs; "
            f"need at least {min_views} (check --board, which counts inner corners)"
        )
    rms_l, k1, d1, _, _ = cv2.calibrateCamera(objs, left_pts, size, None, None)
    rms_r, k2, d2, _, _ = cv2.calibrateCamera(objs, right_pts, size, None, None)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-6)
    rms, k1, d1, k2, d2, r, t, e, f = cv2.stereoCalibrate(
        objs, left_pts, right_pts, k1, d1, k2, d2, size, criteria=criteria, flags=cv2.CALIB_FIX_INTRINSIC
    )
    r1, r2, p1, p2, q, _, _ = cv2.stereoRectify(k1, d1, k2, d2, size, r, t)
    return {
        "size": size, "views": len(objs), "pairs": len(pairs), "rms": rms, "rms_left": rms_l,
        "rms_right": rms_r, "K1": k1, "D1": d1, "K2": k2, "D2": d2, "R": r, "T": t, "E": e, "F": f,
        "R1": r1, "R2": r2, "P1": p1, "P2": p2, "Q": q,
    }


def write(result, out: Path, cols, rows, square):
    fs = cv2.FileStorage(str(out), cv2.FILE_STORAGE_WRITE)
    if not fs.isOpened():
        raise SystemExit(f"error: cannot write {out}")
    fs.write("image_width", int(result["size"][0]))
    fs.write("image_height", int(result["size"][1]))
    fs.write("board_columns", cols)
    fs.write("board_rows", rows)
    fs.write("square_size", float(square))
    fs.write("views", result["views"])
    fs.write("rms", float(result["rms"]))
    for key in ("K1", "D1", "K2", "D2", "R", "T", "E", "F", "R1", "R2", "P1", "P2", "Q"):
        fs.write(key, np.asarray(result[key], dtype=np.float64))
    fs.release()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path, help="recording or image-pair folder")
    ap.add_argument("--board", default="9x6", help="inner corners, COLSxROWS (default 9x6)")
    ap.add_argument("--square", type=float, default=0.025, help="square side (default 0.025, metres)")
    ap.add_argument("--out", type=Path, default=Path("calib.yaml"), help="output YAML (default calib.yaml)")
    ap.add_argument("--min-views", type=int, default=8, help="fewest usable pairs (default 8)")
    args = ap.parse_args(argv)
    try:
        cols, rows = (int(v) for v in args.board.lower().split("x"))
    except ValueError:
        raise SystemExit(f"error: --board must be COLSxROWS, e.g. 9x6, got {args.board}")
    if cols < 2 or rows < 2 or args.square <= 0:
        raise SystemExit("error: --board needs at least 2x2 inner corners and --square must be positive")
    res = calibrate(args.folder, cols, rows, args.square, args.min_views)
    write(res, args.out, cols, rows, args.square)
    baseline = float(np.linalg.norm(res["T"]))
    print(f"used {res['views']} of {res['pairs']} pairs at {res['size'][0]}x{res['size'][1]}")
    print(f"RMS reprojection error: {res['rms']:.4f} px (left {res['rms_left']:.4f}, right {res['rms_right']:.4f})")
    print(f"baseline {baseline:.5f} (units of --square), focal {res['P1'][0, 0]:.2f} px after rectification")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
