"""Domain randomization over the robustness suite's conditions (train/distill --randomize)."""

import json

import numpy as np
import pytest

from gatevision.nav.disturb import Disturbances
from gatevision.nav.env import GateNavEnv, NavEnvConfig
from gatevision.nav.robust import RANDOMIZABLE, randomization
from gatevision.nav.train import NavTrainConfig


def test_each_episode_draws_a_variant_or_none():
    variants = randomization(["current", "murky", "far-gate"])
    env = GateNavEnv(NavEnvConfig(image_size=None, oracle=True, randomize=variants))
    seen = {}
    for seed in range(40):
        _, info = env.reset(seed=seed)
        seen[info["variant"]] = seen.get(info["variant"], 0) + 1
        if info["variant"] == "current":
            assert 0.1 <= np.linalg.norm(env.disturbance.current(0.0)) <= 0.3 + 1e-9
        if info["variant"] == "murky":
            assert env.episode.water.types[0].endswith("III")
        if info["variant"] == "far-gate":
            assert env.episode.start == "far"
        if info["variant"] == "nominal":
            assert env.episode is env.config
    assert set(seen) == {"nominal", "current", "murky", "far-gate"} and min(seen.values()) >= 4
    again = GateNavEnv(NavEnvConfig(image_size=None, oracle=True, randomize=variants))
    for seed in range(5):  # seeded: the same draw
        env.reset(seed=seed)
        again.reset(seed=seed)
        assert env.variant == again.variant and np.allclose(env.state.position, again.state.position)


def test_hard_start_mix_draws_unity_and_hard_episodes():
    env = GateNavEnv(NavEnvConfig(image_size=None, oracle=True, start="unity", randomize=randomization(["hard-start"])))
    seen = {}
    for seed in range(30):
        _, info = env.reset(seed=seed)
        seen[info["variant"]] = seen.get(info["variant"], 0) + 1
        assert env.episode.start == ("hard" if info["variant"] == "hard-start" else "unity")
        if info["variant"] == "hard-start":  # 5-15 m in front of the gate plane, up to 5 m to the side
            assert 5.0 - 1e-6 <= np.linalg.norm((env.state.position - env.gate_centre)[:2]) <= np.hypot(15, 5) + 1e-6
    assert set(seen) == {"nominal", "hard-start"} and min(seen.values()) >= 8


def test_without_randomize_nothing_is_drawn():
    plain, empty = GateNavEnv(NavEnvConfig(image_size=None)), GateNavEnv(NavEnvConfig(image_size=None, randomize=()))
    for seed in range(3):
        a, b = plain.reset(seed=seed)[1], empty.reset(seed=seed)[1]
        assert np.array_equal(a["pose"], b["pose"]) and a["variant"] == "nominal"


def test_randomized_training_config_saves_and_loads_back():
    cfg = NavTrainConfig(features="oracle-bb", env=NavEnvConfig(randomize=randomization(["murky", "latency"])))
    back = NavTrainConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert back == cfg and back.env.randomize[0].water.types == cfg.env.randomize[0].water.types


def test_randomize_errors():
    with pytest.raises(ValueError, match="unknown condition"):
        randomization(["currents"])
    with pytest.raises(ValueError, match="cannot be randomized"):
        randomization(["detector-faults"])
    assert "nominal" not in RANDOMIZABLE and "current" in RANDOMIZABLE
    with pytest.raises(ValueError, match="EpisodeVariant"):
        NavEnvConfig(randomize=(Disturbances(),))


def test_train_cli_with_randomize(tmp_path, capsys):
    from gatevision.nav.cli import main as nav_main

    out = tmp_path / "rand"
    assert nav_main(["train", "--features", "oracle-bb", "--preset", "tiny", "--steps", "64", "--out", str(out),
                     "--episode-steps", "200", "--randomize", "current", "thruster-gain", "--no-progress"]) == 0
    saved = json.loads((out / "nav_config.json").read_text())
    assert [v["name"] for v in saved["env"]["randomize"]] == ["current", "thruster-gain"]
    assert nav_main(["train", "--features", "oracle-bb", "--preset", "tiny", "--out", str(tmp_path / "x"),
                     "--randomize", "curent", "--no-progress"]) == 2
    assert "unknown condition" in capsys.readouterr().err


def test_box_noise_fit_hand_values():
    from gatevision.features.adapter import BoxNoise

    truth = [np.array([[0.5, 0.5, 0.2, 0.1]]), np.array([[0.3, 0.6, 0.4, 0.2]]), np.array([[0.5, 0.5, 0.2, 0.2]]),
             np.zeros((0, 4)), np.zeros((0, 4)), np.zeros((0, 4)), np.zeros((0, 4))]
    pred = np.array([[0.9, 0.52, 0.49, 0.22, 0.1],   # hit: centre errors +0.02, -0.01; size +10%, 0%
                     [0.8, 0.28, 0.61, 0.4, 0.18],    # hit: -0.02, +0.01; 0%, -10%
                     [0.2, 0.5, 0.5, 0.2, 0.2],       # missed (below 0.5)
                     [0.7, 0.5, 0.5, 0.1, 0.1],       # a false box on a negative
                     [0.1, 0, 0, 0, 0], [0.0, 0, 0, 0, 0], [0.4, 0, 0, 0, 0]])
    model, counts = BoxNoise.fit(pred, truth, threshold=0.5)
    assert model.centre_std == pytest.approx(np.std([0.02, -0.01, -0.02, 0.01]))
    assert model.size_std == pytest.approx(np.std([0.1, 0.0, 0.0, -0.1]))
    assert model.miss_prob == pytest.approx(1 / 3) and model.false_prob == pytest.approx(1 / 4)
    assert counts["positives"] == 3 and counts["negatives"] == 4 and counts["detected_positives"] == 2
    with pytest.raises(ValueError, match="positives and negatives"):
        BoxNoise.fit(pred[:3], truth[:3], 0.5)
