"""scripts/env_frames.py: detector frames from the env, labelled from the gate's mask."""

import json
from dataclasses import replace

import numpy as np
import pytest

import conftest

from gatevision.nav.env import GateNavEnv, NavEnvConfig
from gatevision.tinyyolo.data import YoloDataset



def load_script():
    return conftest.load_script("env_frames")


def test_mask_label_matches_the_projected_box_and_turning_away_is_a_negative():
    """Facing the gate from 6 m, the mask's box lies inside the projected 3-D box and covers most
    of it (the projection bounds the tubes' outer corners); turned 180 deg there is no gate pixel."""
    mod = load_script()
    env = GateNavEnv(NavEnvConfig(image_size=64, start="unity"))
    try:
        env.reset(seed=3, options={"start": (0.0, 0.0, -6.0, 0.0)})  # 6 m before the gate on its axis, facing it
        state = env.state
        oracle = env._gate_box(state)
        assert oracle[0] == 1.0
        image, box, usable, ratio = mod.frame_and_box(env, state, min_px=2)
        assert image.shape == (64, 64, 3) and usable and box is not None and ratio is None  # not measured
        ox0, oy0 = oracle[1] - oracle[3] / 2, oracle[2] - oracle[4] / 2
        ox1, oy1 = oracle[1] + oracle[3] / 2, oracle[2] + oracle[4] / 2
        tol = 1.5 / 64  # a pixel of rasterisation
        assert ox0 - tol <= box[0] < box[2] <= ox1 + tol and oy0 - tol <= box[1] < box[3] <= oy1 + tol
        area = (box[2] - box[0]) * (box[3] - box[1])
        assert area > 0.7 * oracle[3] * oracle[4]
        _, away, usable, _ = mod.frame_and_box(env, replace(state, yaw=state.yaw + np.pi), min_px=2)
        assert away is None and usable
    finally:
        env.close()


def test_a_gate_lost_in_the_haze_is_dropped_and_the_gate_comes_back():
    """The generator's signal / clutter measure on the env's frames (scripts/env_frames.py
    --min-visibility): in seed 3's water the gate 6 m out stands out (ratio > 3), 18 m out it is
    lost in the haze (< 1.2, dropped at the generator's 1.2); the image is the same as without the
    measure (the bare render draws no noise of its own), and the hidden gate is put back."""
    mod = load_script()
    env = GateNavEnv(NavEnvConfig(image_size=128, start="hard"))
    try:
        ratios = {}
        for d in (6.0, 18.0):
            env.reset(seed=3, options={"start": (0.0, 0.0, -d, 0.0)})
            state, stream = env.state, env.np_random.bit_generator.state
            image, box, usable, ratios[d] = mod.frame_and_box(env, state, min_px=2, min_visibility=1.2)
            assert box is not None and usable == (ratios[d] >= 1.2)
            after_measured, env.np_random.bit_generator.state = env.np_random.bit_generator.state, stream
            plain, plain_box, _, none = mod.frame_and_box(env, state, min_px=2)
            assert none is None and np.array_equal(plain, image) and plain_box == box
            assert env.np_random.bit_generator.state == after_measured  # the bare render drew nothing of the env's
        assert ratios[6.0] > 3.0 and ratios[18.0] < 1.2
    finally:
        env.close()


def test_writes_a_yolo_folder_the_trainer_reads_and_refuses_bad_counts(tmp_path):
    mod = load_script()
    out = tmp_path / "frames"
    assert mod.main(["--out", str(out), "--episodes", "2", "--test-episodes", "1", "--headings", "4",
                     "--along", "2", "--starts", "unity"]) == 0
    train = YoloDataset.load(out, "train")
    test = YoloDataset.load(out, "test")
    assert 1 <= len(train) <= 12 and 1 <= len(test) <= 6
    assert train.read(0).shape == (256, 256, 3)  # the shipped detector's input size
    with pytest.raises(SystemExit, match="not empty"):
        mod.main(["--out", str(out), "--episodes", "1"])
    faint = tmp_path / "faint"  # no gate is that visible: every positive is dropped as faint, none as a sliver
    assert mod.main(["--out", str(faint), "--episodes", "1", "--test-episodes", "0", "--headings", "4",
                     "--along", "2", "--starts", "unity", "--min-visibility", "1e9"]) == 0
    counts = json.loads((faint / "dataset.json").read_text())["train"]
    assert counts["positive"] == 0 and counts["faint_dropped"] >= 1 and counts["negative"] >= 1
    with pytest.raises(SystemExit, match="--episodes"):
        mod.main(["--out", str(tmp_path / "other"), "--episodes", "-1"])
    with pytest.raises(SystemExit, match="--min-visibility"):
        mod.main(["--out", str(tmp_path / "other"), "--min-visibility", "nan"])
    with pytest.raises(SystemExit, match="unknown start"):
        mod.main(["--out", str(tmp_path / "other"), "--starts", "nowhere"])
