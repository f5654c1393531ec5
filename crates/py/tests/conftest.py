"""Shared fixtures: the command-line binary to compare with, and the scenes."""

from __future__ import annotations

import os
import pathlib
import subprocess
from typing import List

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]


def binary() -> pathlib.Path:
    """STEREOPILOT_BIN, else the release build, else the debug build."""
    env = os.environ.get("STEREOPILOT_BIN")
    candidates = [pathlib.Path(env)] if env else [
        ROOT / "target" / "release" / "stereopilot",
        ROOT / "target" / "debug" / "stereopilot",
    ]
    for c in candidates:
        if c.is_file():
            return c
    raise RuntimeError(
        f"no stereopilot binary at {', '.join(map(str, candidates))}: "
        "build it (cargo build --release) or set STEREOPILOT_BIN"
    )


def scenes() -> List[pathlib.Path]:
    """The bundled scene, then every shared MiddEval3 scene beside the repository."""
    found = [ROOT / "data" / "tsukuba"]
    shared = ROOT.parent / "shared" / "data" / "middlebury"
    if shared.is_dir():
        found += sorted(p for p in shared.iterdir() if (p / "im0.png").is_file())
    return found


@pytest.fixture(scope="session")
def cli():
    exe = binary()

    def run(*args: str, check: bool = True) -> subprocess.CompletedProcess:
        r = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True)
        if check and r.returncode != 0:
            raise AssertionError(f"stereopilot {' '.join(map(str, args))}: {r.stderr}")
        return r

    return run
