"""The Matcher against the command line, bit for bit, and its handling of arrays."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import stereopilot
from stereopilot import middlebury

from conftest import scenes

SCENES = scenes()


def bits(d: np.ndarray) -> np.ndarray:
    """The float bits, every NaN made the same NaN."""
    d = np.where(np.isnan(d), np.float32(np.nan), d).astype(np.float32)
    return d.view(np.uint32)


def same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and np.array_equal(bits(a), bits(b))


@pytest.fixture(scope="module")
def tsukuba():
    return middlebury.load(SCENES[0])


@pytest.mark.parametrize("preset", stereopilot.PRESETS)
@pytest.mark.parametrize("scene", SCENES, ids=[s.name for s in SCENES])
def test_every_preset_gives_the_clis_pfm(cli, tmp_path, scene, preset):
    s = middlebury.load(scene)
    pfm = tmp_path / "d.pfm"
    cli("disparity", scene / "im0.png", scene / "im1.png", "--pfm", pfm,
        "--preset", preset, "--max-disp", s.ndisp)
    ours = stereopilot.Matcher(preset, max_disp=s.ndisp).compute(s.left, s.right)
    theirs = middlebury.read_pfm(pfm)
    assert same(ours, theirs), f"{scene.name} {preset}: {np.sum(bits(ours) != bits(theirs))} pixels differ"


def test_settings_override_the_preset_as_flags_do(cli, tmp_path, tsukuba):
    s = tsukuba
    pfm = tmp_path / "d.pfm"
    cli("disparity", SCENES[0] / "im0.png", SCENES[0] / "im1.png", "--pfm", pfm,
        "--preset", "balanced", "--window", "7", "--census", "7x5", "--lr-check", "-1",
        "--speckle-size", "0", "--uniqueness", "10", "--max-disp", "32")
    m = stereopilot.Matcher("balanced", max_disp=32, window=7, census="7x5", lr_check=-1,
                            speckle_size=0, uniqueness=10)
    assert same(m.compute(s.left, s.right), middlebury.read_pfm(pfm))
    assert m.method == "dense census 7x5 7x7 +unique +subpixel +fill"


def test_colour_input_is_the_clis_grey(cli, tmp_path):
    cv2 = pytest.importorskip("cv2")
    scene = SCENES[0]
    bgr_l = cv2.imread(str(scene / "im0.png"), cv2.IMREAD_COLOR)
    bgr_r = cv2.imread(str(scene / "im1.png"), cv2.IMREAD_COLOR)
    assert bgr_l.ndim == 3
    pfm = tmp_path / "d.pfm"
    cli("disparity", scene / "im0.png", scene / "im1.png", "--pfm", pfm, "--preset", "fast")
    m = stereopilot.Matcher("fast")
    theirs = middlebury.read_pfm(pfm)
    assert same(m.compute(bgr_l, bgr_r, color="bgr"), theirs)
    # RGB by reversing the channel axis: a negative stride.
    rgb_l, rgb_r = bgr_l[..., ::-1], bgr_r[..., ::-1]
    assert same(m.compute(rgb_l, rgb_r, color="rgb"), theirs)
    assert same(m.compute(np.ascontiguousarray(rgb_l), np.ascontiguousarray(rgb_r), color="rgb"), theirs)


def strided_variants(img: np.ndarray):
    h, w = img.shape
    padded = np.zeros((h, w + 13), np.uint8)
    padded[:, :w] = img
    yield "padded rows", padded[:, :w]
    wide = np.zeros((h, 2 * w), np.uint8)
    wide[:, ::2] = img
    yield "column step 2", wide[:, ::2]
    yield "Fortran order", np.asfortranarray(img)
    flipped = np.ascontiguousarray(img[::-1])
    yield "negative row stride", flipped[::-1]
    big = np.zeros((h + 3, w + 5), np.uint8)
    big[3:, 5:] = img
    yield "offset window", big[3:, 5:]


@pytest.mark.parametrize("preset", ["fast", "balanced"])
def test_strided_and_non_contiguous_inputs(tsukuba, preset):
    m = stereopilot.Matcher(preset, max_disp=tsukuba.ndisp)
    want = m.compute(tsukuba.left, tsukuba.right)
    for (name, l), (_, r) in zip(strided_variants(tsukuba.left), strided_variants(tsukuba.right)):
        assert same(m.compute(l, r), want), name
    # One side strided, the other not.
    l = next(strided_variants(tsukuba.left))[1]
    assert same(m.compute(l, tsukuba.right), want)


def test_out_is_filled_and_returned(tsukuba):
    m = stereopilot.Matcher("fast", max_disp=16)
    want = m.compute(tsukuba.left, tsukuba.right)
    out = np.full(tsukuba.left.shape, 7.0, np.float32)
    got = m.compute(tsukuba.left, tsukuba.right, out=out)
    assert got is out
    assert same(out, want)
    assert want.dtype == np.float32 and want.shape == tsukuba.left.shape
    steer = stereopilot.Matcher("steer", max_disp=16).compute(tsukuba.left, tsukuba.right)
    assert np.isnan(steer).any() and (steer[~np.isnan(steer)] >= 0).all()


def test_one_matcher_takes_a_new_size(tsukuba):
    m = stereopilot.Matcher("fast", max_disp=16)
    a = m.compute(tsukuba.left, tsukuba.right)
    small = m.compute(tsukuba.left[:100, :200].copy(), tsukuba.right[:100, :200].copy())
    assert small.shape == (100, 200)
    assert same(m.compute(tsukuba.left, tsukuba.right), a)


def test_bad_arrays_raise_value_error(tsukuba):
    m = stereopilot.Matcher("fast", max_disp=16)
    l, r = tsukuba.left, tsukuba.right
    with pytest.raises(ValueError, match="uint8"):
        m.compute(l.astype(np.float32), r)
    with pytest.raises(ValueError, match="uint8"):
        m.compute(l, r.astype(np.uint16))
    with pytest.raises(ValueError, match="left is 384x288 but right is 383x288"):
        m.compute(l, r[:, 1:])
    with pytest.raises(ValueError, match="HxW"):
        m.compute(l[None], r[None])
    with pytest.raises(ValueError, match="HxW"):
        m.compute(l[0], r[0])
    with pytest.raises(ValueError, match="color='bgr'"):
        m.compute(np.dstack([l] * 3), np.dstack([r] * 3))
    with pytest.raises(ValueError, match="HxW"):
        m.compute(np.dstack([l] * 4), np.dstack([r] * 4), color="bgr")
    with pytest.raises(ValueError, match="takes no color"):
        m.compute(l, r, color="rgb")
    with pytest.raises(ValueError, match="color"):
        m.compute(np.dstack([l] * 3), np.dstack([r] * 3), color="hsv")
    with pytest.raises(ValueError, match="out"):
        m.compute(l, r, out=np.empty((288, 383), np.float32))
    with pytest.raises(ValueError, match="out"):
        m.compute(l, r, out=np.empty((288, 384), np.float64))
    with pytest.raises(ValueError, match="out"):
        m.compute(l, r, out=np.empty((384, 288), np.float32).T)
    ro = np.empty((288, 384), np.float32)
    ro.flags.writeable = False
    with pytest.raises(ValueError, match="out"):
        m.compute(l, r, out=ro)
    with pytest.raises(ValueError, match="empty"):
        m.compute(l[:0], r[:0])
    with pytest.raises(ValueError, match="wider than the image"):
        m.compute(l[:, :10].copy(), r[:, :10].copy())
    with pytest.raises(TypeError, match="numpy array"):
        m.compute(l.tolist(), r)
    # The matcher still works after every refusal.
    assert m.compute(l, r).shape == l.shape


@pytest.mark.parametrize(
    "kwargs, flags",
    [
        (dict(window=8), ["--window", "8"]),
        (dict(window=65), ["--window", "65"]),
        (dict(paths=6), ["--paths", "6"]),
        (dict(census="9y7"), ["--census", "9y7"]),
        (dict(census="9x9"), ["--census", "9x9"]),
        (dict(preset=None, seg_k=3), ["--seg-k", "3"]),
        (dict(min_disp=64, max_disp=64), ["--min-disp", "64", "--max-disp", "64"]),
        (dict(preset=None, prefilter="xsobel", cost="census"), ["--prefilter", "xsobel", "--cost", "census"]),
        (dict(uniqueness=100), ["--uniqueness", "100"]),
        (dict(preset="fast", lr_check=1), ["--preset", "fast", "--lr-check", "1"]),
        (dict(texture=-1.0), ["--texture", "-1"]),
        (dict(preset=None, mode="sgm", p1=50, p2=10), ["--mode", "sgm", "--p1", "50", "--p2", "10"]),
    ],
)
def test_bad_settings_raise_the_clis_message(cli, tmp_path, kwargs, flags):
    with pytest.raises(ValueError) as e:
        stereopilot.Matcher(**kwargs)
    scene = SCENES[0]
    r = cli("disparity", scene / "im0.png", scene / "im1.png", "--pfm", tmp_path / "x.pfm",
            *flags, check=False)
    assert r.returncode != 0
    assert str(e.value) in r.stderr, (str(e.value), r.stderr)
    assert not (tmp_path / "x.pfm").exists()


def test_bad_choices_and_numbers_raise_value_error():
    for kw in (dict(cost="sadd"), dict(mode="fast"), dict(subpixel="cubic"),
               dict(prefilter="sobel"), dict(preset="turbo"), dict(window=-1),
               dict(threads=0), dict(threads=1000), dict(max_disp=-5)):
        with pytest.raises(ValueError):
            stereopilot.Matcher(**kw)
    with pytest.raises(ValueError, match="expected one of sad, ssd, census, zncc"):
        stereopilot.Matcher(cost="sadd")
    with pytest.raises(TypeError):
        stereopilot.Matcher(windw=9)


def test_two_threads_on_separate_matchers_give_the_same_maps():
    s = [middlebury.load(p) for p in SCENES[:3]]
    alone = [stereopilot.Matcher("balanced", max_disp=x.ndisp).compute(x.left, x.right) for x in s]
    results = {}

    def work(k: int) -> None:
        m = stereopilot.Matcher("balanced", max_disp=s[0].ndisp)
        out = []
        for _ in range(3):
            for x in s:
                m2 = m if x.ndisp == s[0].ndisp else stereopilot.Matcher("balanced", max_disp=x.ndisp)
                out.append(m2.compute(x.left, x.right))
        results[k] = out

    ts = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    for k in range(2):
        for i, d in enumerate(results[k]):
            assert same(d, alone[i % len(s)]), (k, i)


def test_one_matcher_shared_by_threads_refuses_rather_than_crashes(tsukuba):
    m = stereopilot.Matcher("quality", max_disp=16)
    errors = []

    def work() -> None:
        for _ in range(5):
            try:
                m.compute(tsukuba.left, tsukuba.right)
            except RuntimeError as e:
                errors.append(str(e))

    ts = [threading.Thread(target=work) for _ in range(3)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert all("one Matcher per thread" in e for e in errors)


def test_matching_threads_give_the_same_map(tsukuba):
    one = stereopilot.Matcher("quality", max_disp=16).compute(tsukuba.left, tsukuba.right)
    two = stereopilot.Matcher("quality", max_disp=16, threads=2).compute(tsukuba.left, tsukuba.right)
    assert same(one, two)


def test_repr_and_properties():
    m = stereopilot.Matcher("quality", max_disp=48, min_disp=4)
    assert (m.min_disp, m.max_disp, m.preset, m.threads) == (4, 48, "quality", 1)
    assert "SGM census 5x5 1x1" in repr(m)
    assert stereopilot.Matcher(None).preset is None


def test_compute_releases_the_gil(tsukuba):
    # Python code runs in another thread while a frame is matched. Held for the whole frame,
    # the GIL would let the counting loop run only around the call (a switch interval,
    # 0.1 ms here); released, it counts throughout.
    import sys
    import time

    big_l = np.tile(tsukuba.left, (2, 2))
    big_r = np.tile(tsukuba.right, (2, 2))
    m = stereopilot.Matcher("quality", max_disp=16)
    m.compute(big_l, big_r)
    state = {"ticks": 0, "stop": False}

    def count() -> None:
        while not state["stop"]:
            state["ticks"] += 1

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-4)
    t = threading.Thread(target=count)
    try:
        t.start()
        time.sleep(0.05)
        t0, c0 = time.perf_counter(), state["ticks"]
        time.sleep(0.1)  # the rate when nothing else holds the GIL
        rate = (state["ticks"] - c0) / (time.perf_counter() - t0)
        t0, c0 = time.perf_counter(), state["ticks"]
        for _ in range(3):
            m.compute(big_l, big_r)
        during = (state["ticks"] - c0) / (time.perf_counter() - t0)
    finally:
        state["stop"] = True
        t.join()
        sys.setswitchinterval(old)
    assert during > 0.1 * rate, (during, rate)
