"""Type stubs for the native half of stereopilot (built from crates/py/src/lib.rs)."""

from typing import Any, Dict, List, Optional, Tuple

import numpy as np
import numpy.typing as npt

PRESETS: List[str]
"""The preset names: fast, balanced, quality, steer, planes."""
VECTOR_UNIT: str
"""Which vector kernels run on this CPU (AVX2, NEON or portable)."""
DEVICES: List[str]
"""The devices this build can match on: ["cpu"], or ["cpu", "gpu"] with the gpu feature."""

class DeviceUnavailable(RuntimeError):
    """The device asked for cannot match here: the GPU in a build without the gpu feature,
    or no GPU adapter at all."""

class Matcher:
    """A stereo matcher with the command line's settings.

    ``Matcher(preset="balanced", max_disp=64, min_disp=0, **overrides)``: every keyword is a
    ``stereopilot`` matching flag (``lr_check`` is ``--lr-check``) with the same values; a
    keyword left at None keeps the preset's value (``preset=None``: the library defaults).
    The settings are validated here: a bad one raises ValueError with the command line's
    message. Buffers are sized on the first ``compute`` of an image size and reused, so a
    Matcher reused across frames allocates nothing but its result (none with ``out=``).
    ``compute`` releases the GIL; use one Matcher per thread (a second thread computing on
    the same Matcher at once gets a RuntimeError).

    ``device="gpu"`` matches with wgpu compute shaders, the map equal to the CPU's bit for
    bit, in a package built with the ``gpu`` feature (``maturin build --features gpu``;
    :data:`DEVICES` lists what this build has). Asking for it without the feature, or where
    no GPU adapter exists, raises :class:`DeviceUnavailable`; settings the GPU does not
    match (the speckle filter, the segment fill, ...) raise ValueError.
    """

    def __init__(
        self,
        preset: Optional[str] = "balanced",
        max_disp: int = 64,
        min_disp: int = 0,
        *,
        cost: Optional[str] = None,
        census: Optional[str] = None,
        prefilter: Optional[str] = None,
        window: Optional[int] = None,
        mode: Optional[str] = None,
        texture: Optional[float] = None,
        widen: Optional[int] = None,
        uniqueness: Optional[int] = None,
        subpixel: Optional[str] = None,
        lr_check: Optional[int] = None,
        speckle_size: Optional[int] = None,
        speckle_range: Optional[float] = None,
        fill: Optional[bool] = None,
        segments: Optional[bool] = None,
        seg_k: Optional[int] = None,
        seg_min_size: Optional[int] = None,
        seg_reach: Optional[int] = None,
        seg_max_measured: Optional[float] = None,
        seg_min_inliers: Optional[int] = None,
        seg_share: Optional[float] = None,
        seg_tolerance: Optional[float] = None,
        p1: Optional[int] = None,
        p2: Optional[int] = None,
        paths: Optional[int] = None,
        threads: int = 1,
        device: str = "cpu",
    ) -> None: ...
    def compute(
        self,
        left: npt.NDArray[np.uint8],
        right: npt.NDArray[np.uint8],
        out: Optional[npt.NDArray[np.float32]] = None,
        color: Optional[str] = None,
    ) -> npt.NDArray[np.float32]:
        """Matches a rectified pair into left-image disparities: float32 HxW, NaN where
        invalid. ``left``/``right``: uint8 HxW (any strides), or HxWx3 with ``color="bgr"``
        (cv2.imread) or ``"rgb"``, matched as BT.601 luma. ``out``: a C-contiguous float32
        HxW array to write into (and return). Wrong dtype, shape or sizes: ValueError."""
        ...
    def _checks(
        self,
        left: npt.NDArray[np.uint8],
        right: npt.NDArray[np.uint8],
        out: Optional[npt.NDArray[np.float32]] = None,
        color: Optional[str] = None,
    ) -> None:
        """compute's argument checks alone, for timing the call overhead."""
        ...
    @property
    def method(self) -> str:
        """The method's short name, e.g. ``dense census 5x5 9x9 +subpixel +lr``."""
    @property
    def min_disp(self) -> int: ...
    @property
    def max_disp(self) -> int: ...
    @property
    def preset(self) -> Optional[str]: ...
    @property
    def threads(self) -> int: ...
    @property
    def device(self) -> str:
        """Where it matches: "cpu" or "gpu"."""
        ...
    @property
    def runs_on(self) -> Optional[str]:
        """Where the last image size's matcher runs ("1 thread(s)", or the GPU adapter and
        its kind; lavapipe's says Cpu); None before the first compute."""
        ...

def encode(left_speed: int, right_speed: int, order: str = "left-right") -> int: ...
def decide(
    disparity: npt.NDArray[np.float32],
    max_disp: float,
    policy: str = "default",
    close: float = 0.8,
    rows: Tuple[float, float] = (0.0, 1.0),
    when_blind: str = "turn",
    order: str = "left-right",
) -> Dict[str, Any]: ...
def load_scene(path: str) -> Dict[str, Any]: ...
def score(
    disp: npt.NDArray[np.float32],
    truth: npt.NDArray[np.float32],
    mask: npt.NDArray[np.uint8],
) -> Dict[str, Any]: ...
def read_pfm(path: str) -> npt.NDArray[np.float32]: ...
def write_pfm(path: str, disp: npt.NDArray[np.float32]) -> None: ...
def sim_run(
    world: str,
    seconds: float = 60.0,
    policy: str = "default",
    fps: float = 15.0,
    seed: int = 0,
    preset: str = "steer",
    max_disp: int = 64,
    threads: int = 1,
) -> Dict[str, Any]: ...
