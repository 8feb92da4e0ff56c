"""The import boundaries the README promises: sim/datagen without torch, tinyyolo without
pybullet/gymnasium/sim, SB3 only behind nav/sb3.py and features/sb3.py, nothing imports a
CLI module."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "gatevision"


def _loaded(module: str) -> set[str]:
    code = f"import sys, {module}; print(' '.join(sorted(m.split('.')[0] for m in sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return set(out.split())


@pytest.mark.parametrize("module, forbidden", [
    ("gatevision.sim", {"torch", "gymnasium", "stable_baselines3", "onnxruntime"}),
    ("gatevision.datagen", {"torch", "gymnasium", "stable_baselines3", "onnxruntime"}),
    ("gatevision.tinyyolo", {"pybullet", "gymnasium", "stable_baselines3"}),
    ("gatevision.weights", {"torch", "pybullet", "gymnasium"}),
    ("gatevision.pilot", {"stable_baselines3", "sb3_contrib", "gymnasium", "pybullet"}),  # the onboard loop
])
def test_import_boundaries(module, forbidden):
    assert not (_loaded(module) & forbidden)


def test_tinyyolo_does_not_load_sim():
    code = "import sys, gatevision.tinyyolo; print(any(m.startswith('gatevision.sim') for m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_sb3_only_in_its_two_modules_and_no_cli_imports():
    doors = {PKG / "nav" / "sb3.py", PKG / "features" / "sb3.py"}
    sb3 = re.compile(r"^\s*(from|import)\s+(stable_baselines3|sb3_contrib)\b", re.M)
    cli = re.compile(r"^\s*from\s+gatevision\.\w+\.cli\s+import|^\s*import\s+gatevision\.\w+\.cli", re.M)
    for f in PKG.rglob("*.py"):
        text = f.read_text()
        if f not in doors:
            assert not sb3.search(text), f"{f} imports SB3 directly"
        assert not cli.search(text), f"{f} imports a CLI module"


def test_nav_never_calls_pybullet():
    """The env is a gymnasium shell: collisions and positions are PoolWorld's queries."""
    pattern = re.compile(r"^\s*(from|import)\s+pybullet\b", re.M)
    for f in (PKG / "nav").rglob("*.py"):
        assert not pattern.search(f.read_text()), f"{f} imports pybullet"
