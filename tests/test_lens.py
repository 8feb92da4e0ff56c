"""Random optics per image (sim.lens, --optics random): geometry changes, labels stay exact."""

import json

import numpy as np
import pytest

from gatevision.datagen import DatagenConfig, generate
from gatevision.datagen.scene import mask_box
from gatevision.sim import CameraConfig
from gatevision.sim.lens import Optics, OpticsRanges, distort_frame, distortion_maps, draw_optics
from gatevision.sim.world import Frame


def test_distortion_maps_hand_values():
    w = h = 101  # centre pixel 50, half-diagonal 50 * sqrt(2)
    mx, my = distortion_maps(w, h, k1=0.0)
    assert np.allclose(mx, np.arange(w)[None, :]) and np.allclose(my, np.arange(h)[:, None])
    mx, my = distortion_maps(w, h, k1=-0.2)
    half_diag = np.hypot(50.5, 50.5)
    x = 50 + 0.5 * half_diag  # r_d = 0.5 along +x (row 50)
    col = int(round(x))
    r_d = (col - 50) / half_diag
    assert mx[50, col] == pytest.approx(50 + r_d / (1 - 0.2 * r_d ** 2) * half_diag, abs=1e-3)  # reads further out
    assert mx[50, col] > col and my[50, col] == pytest.approx(50)


def test_distorted_mask_box_bends_with_the_frame():
    h = w = 64
    seg = -np.ones((h, w), np.int32)
    seg[10:20, 40:60] = 7
    frame = Frame(rgb=np.zeros((h, w, 3), np.uint8), range=np.ones((h, w), np.float32), segmentation=seg)
    barrel = distort_frame(frame, -0.25)
    a, b = mask_box(frame.segmentation == 7), mask_box(barrel.segmentation == 7)
    assert b[2] - b[0] < a[2] - a[0]  # barrel distortion pulls an off-centre object towards the centre
    assert distort_frame(frame, 0.0) is frame


def test_random_optics_dataset(tmp_path):
    ranges = OpticsRanges()
    draws = [draw_optics(np.random.default_rng(s), ranges) for s in range(300)]
    assert {d.aspect for d in draws} == set(ranges.aspects)
    assert all(50 <= d.vfov_deg <= 75 and -0.25 <= d.k1 <= 0.08 for d in draws)
    assert 0.2 < np.mean([d.k1 == 0 for d in draws]) < 0.4
    assert Optics(16 / 9, 60.0, 0.0).camera(CameraConfig()).name == "paper"
    cfg = DatagenConfig(n=6, test_n=0, seed=1, camera=CameraConfig(width=96, height=96), optics="random")
    generate(cfg, tmp_path / "a", progress=False)
    generate(cfg, tmp_path / "b", progress=False)
    rec = [json.loads(line) for line in (tmp_path / "a" / "manifest.jsonl").read_text().splitlines()]
    assert rec == [json.loads(line) for line in (tmp_path / "b" / "manifest.jsonl").read_text().splitlines()]
    assert all("optics" in r for r in rec) and len({r["optics"]["vfov_deg"] for r in rec}) == len(rec)
    with pytest.raises(ValueError, match="optics"):
        DatagenConfig(optics="fisheye")
