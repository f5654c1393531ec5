"""tools/calibrate.py on synthetic chessboard views with known intrinsics and baseline.

The views are rendered here: a chessboard texture is warped by the exact homography of a
known pose into each ideal (pinhole) camera, then pushed through each camera's lens
distortion, so the true K, D, R and T are known and calibration must recover them.

    .venv/bin/python -m pytest tools/test_calibrate.py -q
"""
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

TOOLS = Path(__file__).resolve().parent
sys.path.insert(0, str(TOOLS))
import calibrate  # noqa: E402

SIZE = (640, 480)
COLS, ROWS, SQUARE = 9, 6, 0.03
K1 = np.array([[520.0, 0, 318.5], [0, 521.0, 241.2], [0, 0, 1]])
D1 = np.array([-0.12, 0.05, 0.0006, -0.0004, 0.0])
K2 = np.array([[515.0, 0, 322.0], [0, 516.5, 236.8], [0, 0, 1]])
D2 = np.array([-0.10, 0.03, -0.0003, 0.0005, 0.0])
R_LR, _ = cv2.Rodrigues(np.array([0.01, -0.015, 0.005]))
BASELINE = 0.06
T_LR = np.array([-BASELINE, 0.0005, 0.001])  # X_right = R X_left + T
PX_PER_SQUARE = 60


def texture():
    """The board with a one-square white margin; returns image and board->texture map."""
    sq = PX_PER_SQUARE
    squares_x, squares_y = COLS + 1, ROWS + 1
    img = np.full(((squares_y + 2) * sq, (squares_x + 2) * sq), 255, np.uint8)
    for j in range(squares_y):
        for i in range(squares_x):
            if (i + j) % 2 == 0:
                y0, x0 = (j + 1) * sq, (i + 1) * sq
                img[y0:y0 + sq, x0:x0 + sq] = 0
    # The first inner corner is two squares in from the texture's corner.
    ppm = sq / SQUARE
    board_to_tex = np.array([[ppm, 0, 2 * sq], [0, ppm, 2 * sq], [0, 0, 1]])
    return img, board_to_tex


def distortion_map(k, d):
    """For every distorted pixel, where it is in the ideal image."""
    xs, ys = np.meshgrid(np.arange(SIZE[0], dtype=np.float32), np.arange(SIZE[1], dtype=np.float32))
    pts = np.stack([xs.ravel(), ys.ravel()], axis=1).reshape(-1, 1, 2)
    ideal = cv2.undistortPointsIter(pts, k, d, None, k, (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-6))
    ideal = ideal.reshape(SIZE[1], SIZE[0], 2)
    return ideal[..., 0].copy(), ideal[..., 1].copy()


def render(tex, board_to_tex, k, dmap, rvec, tvec):
    r, _ = cv2.Rodrigues(rvec)
    # Board plane (z = 0) to ideal image: K [r1 r2 t].
    h_board = k @ np.column_stack([r[:, 0], r[:, 1], tvec])
    h = h_board @ np.linalg.inv(board_to_tex)
    # Render at 2x and shrink, so the edges are anti-aliased like a real camera's.
    s = np.diag([2.0, 2.0, 1.0])
    big = cv2.warpPerspective(tex, s @ h, (SIZE[0] * 2, SIZE[1] * 2), flags=cv2.INTER_LINEAR, borderValue=160)
    ideal = cv2.resize(big, SIZE, interpolation=cv2.INTER_AREA)
    return cv2.remap(ideal, dmap[0], dmap[1], cv2.INTER_LINEAR, borderValue=160)


def poses(n, rng):
    out = []
    centre = np.array([(COLS - 1) * SQUARE / 2, (ROWS - 1) * SQUARE / 2, 0])
    while len(out) < n:
        rvec = rng.uniform(-0.45, 0.45, 3)
        rvec[2] = rng.uniform(-0.3, 0.3)
        r, _ = cv2.Rodrigues(rvec)
        z = rng.uniform(0.45, 0.8)
        target = np.array([rng.uniform(-0.08, 0.08), rng.uniform(-0.06, 0.06), z])
        tvec = target - r @ centre
        # Keep the whole board well inside both views.
        obj = calibrate.board_points(COLS, ROWS, SQUARE).astype(np.float64)
        ok = True
        for k, d, rr, tt in [(K1, D1, r, tvec), (K2, D2, R_LR @ r, R_LR @ tvec + T_LR)]:
            img, _ = cv2.projectPoints(obj, cv2.Rodrigues(rr)[0], tt, k, d)
            img = img.reshape(-1, 2)
            if img[:, 0].min() < 40 or img[:, 1].min() < 40 or img[:, 0].max() > SIZE[0] - 40 or img[:, 1].max() > SIZE[1] - 40:
                ok = False
        if ok:
            out.append((rvec, tvec))
    return out


@pytest.fixture(scope="module")
def views(tmp_path_factory):
    folder = tmp_path_factory.mktemp("board")
    (folder / "left").mkdir()
    (folder / "right").mkdir()
    tex, b2t = texture()
    maps = (distortion_map(K1, D1), distortion_map(K2, D2))
    rng = np.random.default_rng(7)
    for i, (rvec, tvec) in enumerate(poses(14, rng)):
        r, _ = cv2.Rodrigues(rvec)
        left = render(tex, b2t, K1, maps[0], rvec, tvec)
        rr = R_LR @ r
        right = render(tex, b2t, K2, maps[1], cv2.Rodrigues(rr)[0].ravel(), R_LR @ tvec + T_LR)
        cv2.imwrite(str(folder / "left" / f"view{i:02d}.png"), left)
        cv2.imwrite(str(folder / "right" / f"view{i:02d}.png"), right)
    return folder


def test_recovers_intrinsics_and_baseline(views, tmp_path):
    out = tmp_path / "calib.yaml"
    run = subprocess.run(
        [sys.executable, str(TOOLS / "calibrate.py"), str(views), "--board", f"{COLS}x{ROWS}",
         "--square", str(SQUARE), "--out", str(out)],
        capture_output=True, text=True, timeout=300,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    assert "RMS reprojection error:" in run.stdout, run.stdout
    rms = float(run.stdout.split("RMS reprojection error:")[1].split()[0])
    assert rms < 0.5, run.stdout

    fs = cv2.FileStorage(str(out), cv2.FILE_STORAGE_READ)
    t = fs.getNode("T").mat().ravel()
    k1 = fs.getNode("K1").mat()
    k2 = fs.getNode("K2").mat()
    d1 = fs.getNode("D1").mat().ravel()
    r = fs.getNode("R").mat()
    assert int(fs.getNode("image_width").real()) == SIZE[0]
    assert abs(fs.getNode("rms").real() - rms) < 1e-3
    for key in ("R1", "R2", "P1", "P2"):
        assert fs.getNode(key).mat() is not None, key
    fs.release()

    baseline = np.linalg.norm(t)
    assert abs(baseline - np.linalg.norm(T_LR)) / np.linalg.norm(T_LR) < 0.02, (baseline, t)
    assert t[0] < 0, "the right camera is to the right"
    for got, want in [(k1, K1), (k2, K2)]:
        assert abs(got[0, 0] - want[0, 0]) / want[0, 0] < 0.02, (got, want)
        assert abs(got[0, 2] - want[0, 2]) < 5 and abs(got[1, 2] - want[1, 2]) < 5, (got, want)
    assert abs(d1[0] - D1[0]) < 0.03, d1
    angle = np.linalg.norm(cv2.Rodrigues(r @ R_LR.T)[0])
    assert angle < 0.005, angle


def test_too_few_views_is_a_clear_error(views, tmp_path):
    few = tmp_path / "few"
    (few / "left").mkdir(parents=True)
    (few / "right").mkdir()
    for name in sorted(p.name for p in (views / "left").glob("*.png"))[:3]:
        (few / "left" / name).write_bytes((views / "left" / name).read_bytes())
        (few / "right" / name).write_bytes((views / "right" / name).read_bytes())
    with pytest.raises(SystemExit, match="only 3 of 3 pairs; need at least 8"):
        calibrate.main([str(few), "--out", str(tmp_path / "x.yaml"), "--board", "9x6"])


def test_wrong_board_size_finds_nothing(views, tmp_path):
    with pytest.raises(SystemExit, match="check --board"):
        calibrate.main([str(views), "--board", "7x5", "--out", str(tmp_path / "x.yaml")])


def test_layouts_and_bad_arguments(tmp_path):
    with pytest.raises(SystemExit, match="no frames.csv"):
        calibrate.find_pairs(tmp_path)
    (tmp_path / "pairs").mkdir()
    a = tmp_path / "pairs" / "000001-left.png"
    a.write_bytes(b"")
    assert calibrate.find_pairs(tmp_path) == [(a, tmp_path / "pairs" / "000001-right.png")]
    (tmp_path / "frames.csv").write_text(
        "sequence,timestamp_us,skew_us,left,right,decision,byte\n0,0,0,pairs/a.png,pairs/b.png,,\n"
    )
    assert calibrate.find_pairs(tmp_path) == [(tmp_path / "pairs/a.png", tmp_path / "pairs/b.png")]
    with pytest.raises(SystemExit, match="COLSxROWS"):
        calibrate.main([str(tmp_path), "--board", "nine"])
