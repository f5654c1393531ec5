"""The OpenCV-shaped wrappers, decide, encode and Middlebury scoring against the CLI."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import stereopilot
from stereopilot import cv, middlebury

from conftest import ROOT, scenes

SCENE = scenes()[0]


@pytest.fixture(scope="module")
def tsukuba():
    return middlebury.load(SCENE)


WRAPPERS = [
    ("BM 16/9", lambda: cv.StereoBM_create(16, 9)),
    ("BM 32/15 defaults", lambda: cv.StereoBM_create(32, 15)),
    ("SGBM HH", lambda: cv.StereoSGBM_create(0, 16, 5, 8 * 25, 32 * 25, 1, 0, 10, 100, 2, cv.MODE_HH)),
    ("SGBM min 2", lambda: cv.StereoSGBM_create(2, 16, 3, 0, 0, -1, 0, 0, 0, 0, cv.MODE_SGBM)),
]


@pytest.mark.parametrize("make", [w[1] for w in WRAPPERS], ids=[w[0] for w in WRAPPERS])
def test_cv_wrappers_give_the_maps_of_the_equivalent_flags(cli, tmp_path, tsukuba, make):
    s = make()
    pfm = tmp_path / "d.pfm"
    cli("disparity", SCENE / "im0.png", SCENE / "im1.png", "--pfm", pfm, *s.cli_flags())
    want = cv.to_fixed16(middlebury.read_pfm(pfm), s.getMinDisparity())
    got = s.compute(tsukuba.left, tsukuba.right)
    assert got.dtype == np.int16 and got.shape == tsukuba.left.shape
    assert np.array_equal(got, want)
    invalid = (s.getMinDisparity() - 1) * 16
    assert (got == invalid).any()
    assert (got[got != invalid] >= s.getMinDisparity() * 16).all()
    # Into a given array, and from BGR colour as cv2.imread gives it.
    into = np.zeros_like(got)
    assert s.compute(tsukuba.left, tsukuba.right, into) is into
    assert np.array_equal(into, want)


def test_cv_colour_input_and_setters(cli, tmp_path):
    cv2 = pytest.importorskip("cv2")
    bm = cv.StereoBM_create(16, 9)
    l = cv2.imread(str(SCENE / "im0.png"))
    r = cv2.imread(str(SCENE / "im1.png"))
    pfm = tmp_path / "d.pfm"
    bm.setUniquenessRatio(5)
    bm.setSpeckleWindowSize(50)
    bm.setSpeckleRange(2)
    assert bm.getUniquenessRatio() == 5
    cli("disparity", SCENE / "im0.png", SCENE / "im1.png", "--pfm", pfm, *bm.cli_flags())
    assert np.array_equal(bm.compute(l, r), cv.to_fixed16(middlebury.read_pfm(pfm)))
    with pytest.raises(ValueError, match="even"):
        bm.setBlockSize(8)
    assert bm.getBlockSize() == 9  # a refused value leaves the matcher as it was
    with pytest.raises(ValueError):
        cv.StereoSGBM_create(0, 16, 3, mode=7)
    with pytest.raises(ValueError):
        cv.StereoBM_create(-16, 9)


def test_encode_is_the_protocol_vectors():
    rows = [r for r in (ROOT / "docs" / "protocol-vectors.csv").read_text().splitlines()
            if r and not r.startswith("#")]
    n = 0
    for row in csv.DictReader(rows):
        assert stereopilot.encode(int(row["left"]), int(row["right"]), row["order"]) == int(row["byte"], 16)
        n += 1
    assert n == 512
    for bad in ((8, 0), (0, -9), (100, 0)):
        with pytest.raises(ValueError):
            stereopilot.encode(*bad)
    with pytest.raises(ValueError, match="nibble order"):
        stereopilot.encode(1, 1, "up-down")


@pytest.mark.parametrize("policy", ["default", "seed"])
def test_decide_is_the_clis(cli, tmp_path, tsukuba, policy):
    d = stereopilot.Matcher("steer", max_disp=16).compute(tsukuba.left, tsukuba.right)
    pfm = tmp_path / "d.pfm"
    middlebury.write_pfm(pfm, d)
    j = json.loads(cli("decide", "--disparity", pfm, "--max-disp", "16", "--policy", policy,
                       "--rows", "0..0.7", "--json").stdout)
    got = stereopilot.decide(d, 16, policy, rows=(0.0, 0.7))
    assert got.decision == j["decision"]
    assert got.byte == int(j["byte"], 16)
    assert got.speeds == (j["left"], j["right"])
    assert len(got.regions) == len(j["regions"])
    for g, r in zip(got.regions, j["regions"]):
        assert list(g.columns) == [r["columns"]["start"], r["columns"]["end"]]
        assert g.close == r["close"] and g.pixels == r["pixels"]
        assert g.valid_share == pytest.approx(r["valid_share"])
        assert g.nearest == (None if r["nearest"] is None else pytest.approx(r["nearest"]))
    # A plain near wall: stop or turn, never forward.
    near = np.full((60, 80), 15.0, np.float32)
    assert stereopilot.decide(near, 16).decision != "forward"
    for bad in (dict(policy="fastest"), dict(rows=(0.5, 0.2)), dict(when_blind="wait"),
                dict(order="x"), dict(close=2.0)):
        with pytest.raises(ValueError):
            stereopilot.decide(near, 16, **bad)
    with pytest.raises(ValueError):
        stereopilot.decide(near, 0)
    with pytest.raises(ValueError):
        stereopilot.decide(np.zeros((0, 4), np.float32), 16)


def test_middlebury_load_and_score_is_eval(cli, tmp_path, tsukuba):
    out = tmp_path / "e.json"
    cli("eval", SCENE, "--preset", "fast", "--json", out)
    j = json.loads(out.read_text())["scenes"][0]
    d = stereopilot.Matcher("fast", max_disp=tsukuba.ndisp).compute(tsukuba.left, tsukuba.right)
    m = middlebury.score(d, tsukuba)
    assert list(m.bad_nonocc) == pytest.approx(j["bad_nonocc"])
    assert list(m.bad_all) == pytest.approx(j["bad_all"])
    assert m.avg_err == pytest.approx(j["avg_err"])
    assert m.density == pytest.approx(j["density"])
    assert "nonocc bad%" in str(m)
    assert tsukuba.left.dtype == np.uint8 and tsukuba.truth.dtype == np.float32
    assert tsukuba.ndisp == 16 and np.isnan(tsukuba.truth).any() or tsukuba.truth.min() >= 0
    with pytest.raises(ValueError, match="differ in size"):
        middlebury.score(d[:, 1:], tsukuba)
    with pytest.raises(OSError):
        middlebury.load(tmp_path / "nothing-here")
    with pytest.raises(OSError):
        middlebury.read_pfm(tmp_path / "missing.pfm")


def test_pfm_round_trip(tmp_path):
    d = np.array([[1.5, np.nan], [0.0, 3.25]], np.float32)
    middlebury.write_pfm(tmp_path / "x.pfm", d)
    back = middlebury.read_pfm(tmp_path / "x.pfm")
    assert np.array_equal(back, d, equal_nan=True)
