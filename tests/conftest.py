import importlib.util
from pathlib import Path

import numpy as np
import pytest

from gatevision.datagen.config import DatagenConfig
from gatevision.sim.camera import CameraConfig


@pytest.fixture
def tiny_cfg() -> DatagenConfig:
    """A dataset config small enough to render in about a second."""
    return DatagenConfig(n=8, test_n=4, seed=7, camera=CameraConfig(width=96, height=96))


def iou(a, b) -> float:
    """IoU of two (x0, y0, x1, y1) boxes."""
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)


def load_script(name: str):
    """``scripts/<name>.py`` loaded as a module (scripts are not a package)."""
    spec = importlib.util.spec_from_file_location(name, Path(__file__).resolve().parents[1] / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
