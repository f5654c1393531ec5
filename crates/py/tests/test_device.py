"""Matcher(device=...): the CPU by default; the GPU (wgpu compute shaders) where the package
was built with the gpu feature and an adapter exists, its map equal to the CPU's bit for bit.

Without the feature, or without any adapter, the GPU comparisons skip with a message saying
which, unless STEREOPILOT_GPU_REQUIRED=1 (scripts/test.sh, which builds the wheel with the
feature and installs Mesa's lavapipe) makes that a failure.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

import stereopilot
from stereopilot import middlebury

from conftest import scenes

REQUIRED = os.environ.get("STEREOPILOT_GPU_REQUIRED", "") not in ("", "0")


def bits(d: np.ndarray) -> np.ndarray:
    d = np.where(np.isnan(d), np.float32(np.nan), d).astype(np.float32)
    return d.view(np.uint32)


@pytest.fixture(scope="module")
def tsukuba():
    return middlebury.load(scenes()[0])


def gpu_matcher(*args, **kw):
    """Matcher(..., device="gpu"), or a skip saying why there is none (a failure when the
    GPU is required)."""
    if "gpu" not in stereopilot.DEVICES:
        why = "stereopilot was built without the gpu feature (maturin build --features gpu)"
    else:
        try:
            return stereopilot.Matcher(*args, device="gpu", **kw)
        except stereopilot.DeviceUnavailable as e:
            why = f"no GPU adapter ({e}); install mesa-vulkan-drivers for lavapipe"
    if REQUIRED:
        pytest.fail(f"STEREOPILOT_GPU_REQUIRED is set but {why}")
    pytest.skip(why)


def test_the_default_device_is_the_cpu():
    m = stereopilot.Matcher("quality", max_disp=16)
    assert m.device == "cpu"
    assert m.runs_on is None
    assert stereopilot.Matcher("quality", max_disp=16, device="cpu").device == "cpu"
    assert "cpu" in stereopilot.DEVICES
    assert issubclass(stereopilot.DeviceUnavailable, RuntimeError)


def test_an_unknown_device_is_a_value_error():
    with pytest.raises(ValueError, match='device "tpu": expected "cpu" or "gpu"'):
        stereopilot.Matcher(device="tpu")


@pytest.mark.skipif("gpu" in stereopilot.DEVICES, reason="this build has the gpu feature")
def test_the_gpu_without_the_feature_is_device_unavailable():
    with pytest.raises(stereopilot.DeviceUnavailable, match="--features gpu"):
        stereopilot.Matcher("quality", max_disp=16, speckle_size=0, fill=False, device="gpu")


# Settings the GPU matches bit for bit (keywords as the command line's flags).
GPU_CASES = {
    "quality without map filters": dict(preset="quality", max_disp=16, speckle_size=0, fill=False),
    "sgm census 9x7, 4 paths, every rule": dict(
        preset=None, mode="sgm", cost="census", census="9x7", window=9, paths=4, min_disp=2,
        max_disp=18, texture=2.5, uniqueness=5, subpixel="equiangular", lr_check=0,
    ),
    "dense census": dict(
        preset=None, mode="dense", cost="census", census="9x7", window=7, min_disp=1,
        max_disp=17, texture=2.0, uniqueness=8, subpixel="parabola", lr_check=1,
    ),
    "dense SSD": dict(
        preset=None, mode="dense", cost="ssd", window=9, max_disp=16, uniqueness=10,
        subpixel="equiangular", lr_check=1,
    ),
    "fast (grid census)": dict(preset="fast", max_disp=16),
    "grid x-Sobel SSD, every rule": dict(
        preset=None, mode="grid", cost="ssd", prefilter="xsobel", window=7, min_disp=1,
        max_disp=17, texture=1.0, uniqueness=5, subpixel="parabola",
    ),
    "dense x-Sobel SAD": dict(
        preset=None, mode="dense", cost="sad", prefilter="xsobel", window=9, max_disp=16,
        uniqueness=15, subpixel="parabola", texture=1.0,
    ),
}


@pytest.mark.parametrize("name", list(GPU_CASES))
def test_the_gpu_map_is_the_cpus_bit_for_bit(tsukuba, name):
    kw = dict(GPU_CASES[name])
    preset = kw.pop("preset")
    gpu = gpu_matcher(preset, **kw)
    cpu = stereopilot.Matcher(preset, **kw)
    assert gpu.device == "gpu"
    g = gpu.compute(tsukuba.left, tsukuba.right)
    c = cpu.compute(tsukuba.left, tsukuba.right)
    assert gpu.runs_on.startswith("GPU adapter "), gpu.runs_on
    assert np.isfinite(c).mean() > 0.2, "a real map"
    differ = bits(c) != bits(g)
    assert not differ.any(), f"{name}: {differ.sum()} pixels differ"
    # Reused for another frame (and into out=), the same again.
    out = np.empty_like(g)
    assert gpu.compute(tsukuba.left, tsukuba.right, out=out) is not None
    assert np.array_equal(bits(out), bits(c))


def test_the_gpu_refuses_what_it_does_not_match(tsukuba):
    gpu_matcher("quality", max_disp=16, speckle_size=0, fill=False)
    # The speckle filter (the balanced preset's) does not run on the GPU: a ValueError when
    # the Matcher is made, before any frame.
    with pytest.raises(ValueError, match='speckle filter .*use device="cpu"'):
        stereopilot.Matcher("balanced", max_disp=16, device="gpu")
    # Bad arrays are refused as on the CPU.
    m = gpu_matcher("quality", max_disp=16, speckle_size=0, fill=False)
    with pytest.raises(ValueError):
        m.compute(tsukuba.left, tsukuba.right[:, :-1])
    with pytest.raises(ValueError):
        m.compute(tsukuba.left.astype(np.float32), tsukuba.right)
