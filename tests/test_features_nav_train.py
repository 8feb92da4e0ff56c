"""Feature registry, detector features for a batch of envs, RecurrentPPO training, evaluation."""

import json
from dataclasses import replace

import numpy as np
import pytest
import torch

from gatevision.features import FEATURES, get_feature
from gatevision.features.adapter import BoxNoise, ObservationAdapter
from gatevision.nav import GateNavEnv
from gatevision.nav.env import NavEnvConfig
from gatevision.nav.cli import main as nav_main
from gatevision.nav.evaluate import evaluate_policy, servo_policy, summarize
from gatevision.nav.sb3 import build_model, make_vec_env
from gatevision.nav.train import PPO_PRESETS, NavTrainConfig
from gatevision.tinyyolo import TinyYolo, TinyYoloConfig
from gatevision.tinyyolo.export import export_onnx

TINY_PPO = PPO_PRESETS["tiny"]


@pytest.fixture(scope="module")
def detector(tmp_path_factory):
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("det") / "tiny.onnx"
    return str(export_onnx(TinyYolo(TinyYoloConfig(input_size=64, width=0.125)), path))


def test_registry_has_table6_and_suggests_names():
    table6 = {"bbox", "conv", "conv-fc", "conv-bb", "conv-bb-fc", "raw", "raw-fc", "raw-bb", "raw-bb-fc", "basic",
              "basic-fc", "basic-bb", "basic-bb-fc"}
    assert table6 | {"oracle-bb"} == set(FEATURES)
    assert get_feature("default").name == "bbox"
    assert get_feature("raw-bb-fc").vision_fc == (1024, 256) and get_feature("raw").dp_fc == (1024, 256, 64, 64)
    assert get_feature("conv-fc").vision_fc == (256,) and get_feature("conv").dp_fc == (256, 64, 64, 64)
    with pytest.raises(ValueError, match="basic-bb"):
        get_feature("basic_bb")


@pytest.mark.parametrize("name", sorted(FEATURES))
def test_every_configuration_builds_and_runs_a_forward_pass(name, detector):
    cfg = NavTrainConfig(features=name, detector=detector, env=NavEnvConfig(image_size=64, episode_steps=100), ppo=TINY_PPO)
    venv = make_vec_env(cfg, n_envs=1, seed=0, subprocess=False)
    obs = venv.reset()
    spec = get_feature(name)
    assert ("image" in obs) == spec.keeps_image
    assert ("bbox" in obs) == (spec.with_bbox or spec.vision == "bbox")
    if spec.vision in ("basic", "raw"):
        assert obs[spec.vision].shape[1] == venv.observation_space[spec.vision].shape[0]
    model = build_model(cfg, venv, device="cpu")
    extractor = model.policy.features_extractor
    import torch

    with torch.no_grad():  # the declared size is what a forward pass really returns
        out = extractor({k: torch.as_tensor(v, dtype=torch.float32) for k, v in obs.items()})
    assert out.shape == (1, extractor.features_dim) and extractor.features_dim == spec.dp_fc[-1]
    action, _ = model.predict(obs, state=None, episode_start=np.ones(1, bool), deterministic=True)
    assert action.shape == (1, 4)
    venv.close()


def test_detector_runs_once_per_step_for_all_envs(detector, monkeypatch):
    cfg = NavTrainConfig(features="basic-bb", detector=detector, env=NavEnvConfig(image_size=64, episode_steps=100),
                         ppo=TINY_PPO)
    venv = make_vec_env(cfg, n_envs=3, seed=0, subprocess=False)
    calls = []
    featurizer = venv.adapter.featurizer
    real = featurizer.detector.__call__

    def counting(images, outputs):
        calls.append(len(images))
        return real(images, outputs=outputs)

    # a dunder is looked up on the type, so the type's __call__ is what must be counted
    monkeypatch.setattr(type(featurizer.detector), "__call__", lambda self, images, outputs: counting(images, outputs))
    venv.reset()
    for _ in range(4):
        obs, *_ = venv.step(np.zeros((3, 4), np.float32))
    assert calls == [3] * 5 and "image" not in obs  # the rollout buffer never sees images
    venv.close()


def test_feature_errors(detector, tmp_path):
    env = GateNavEnv(image_size=32)
    with pytest.raises(ValueError, match="expects 64x64"):
        ObservationAdapter(get_feature("bbox"), env.observation_space, detector)
    env64 = GateNavEnv(image_size=64)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        ObservationAdapter(get_feature("bbox"), env64.observation_space, str(tmp_path / "missing.onnx"))
    with pytest.raises(ValueError, match="needs a detector"):
        ObservationAdapter(get_feature("raw"), env64.observation_space, None)
    with pytest.raises(ValueError, match="unknown feature"):
        NavTrainConfig(features="basicbb")
    assert nav_main(["train", "--features", "bassic-bb", "--out", str(tmp_path / "x")]) == 2


def test_box_noise_model():
    rng = np.random.default_rng(0)
    boxes = np.tile(np.array([[1.0, 0.5, 0.5, 0.3, 0.2]], np.float32), (2000, 1))
    noisy = BoxNoise(centre_std=0.02, size_std=0.1, miss_prob=0.1, false_prob=0.0).apply(boxes, rng)
    assert abs((noisy[:, 0] < 0.5).mean() - 0.1) < 0.03
    assert abs(noisy[noisy[:, 0] > 0.5, 1].std() - 0.02) < 0.005
    empty = BoxNoise(false_prob=0.2).apply(np.zeros((2000, 5), np.float32), rng)
    assert abs((empty[:, 0] > 0.5).mean() - 0.2) < 0.03


def test_metrics_on_scripted_episodes():
    def ep(outcome, collisions=0, path=10.0, shortest=5.0, steps=100):
        return {"outcome": outcome, "return": 1.0, "eval_reward_mean": 0.5, "length": steps, "collisions": collisions,
                "path_length": path, "shortest": shortest, "time_s": steps * 0.2}
    s = summarize([ep("success"), ep("success", collisions=2, path=5.0), ep("missed"), ep("emerged"), ep("timeout")], 1.0)
    assert s["q_S"] == pytest.approx(2 / 4) and s["q_M"] == pytest.approx(1 / 4) and s["q_E"] == pytest.approx(1 / 4)
    assert s["success_rate"] == pytest.approx(2 / 5) and s["q_C"] == pytest.approx(1 / 4)
    assert s["collision_share"] == pytest.approx(1 / 5)
    assert s["mean_eval_return"] == pytest.approx(50.0) and s["mean_eval_reward_per_step"] == pytest.approx(0.5)
    assert s["spl"] == pytest.approx((0.5 + 1.0) / 5)
    assert s["it_per_s"] == pytest.approx(500)


def test_evaluation_with_known_controllers():
    cfg = NavTrainConfig(features="oracle-bb", env=NavEnvConfig(episode_steps=1000))
    good = evaluate_policy(servo_policy(2), cfg, episodes=4, seed=0, n_envs=2)["summary"]
    assert good["q_S"] == 1.0 and good["episodes"] == 4

    def surface(obs, starts):
        return np.tile(np.array([0, 0, 1, 0], np.float32), (len(obs["imu"]), 1))

    bad = evaluate_policy(surface, cfg, episodes=3, seed=0, n_envs=2)["summary"]
    assert bad["q_E"] == 1.0 and bad["q_S"] == 0.0 and bad["mean_length"] < 20


def test_cli_train_save_load_eval(tmp_path, detector, capsys):
    out = tmp_path / "ctrl"
    rc = nav_main(["train", "--features", "oracle-bb", "--preset", "tiny", "--steps", "200", "--out", str(out),
                   "--episode-steps", "200", "--no-progress"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["steps"] >= 200
    for name in ("best.zip", "last.zip", "nav_config.json", "eval_history.json", "summary.json"):
        assert (out / name).is_file(), name
    assert nav_main(["train", "--features", "oracle-bb", "--preset", "tiny", "--out", str(out), "--no-progress"]) == 2
    assert "--resume" in capsys.readouterr().err
    rc = nav_main(["train", "--features", "oracle-bb", "--preset", "tiny", "--steps", "400", "--out", str(out),
                   "--episode-steps", "200", "--no-progress", "--resume"])
    assert rc == 0 and json.loads(capsys.readouterr().out)["steps"] >= 400
    rc = nav_main(["eval", "--model", str(out / "best.zip"), "--episodes", "3", "--envs", "2",
                   "--video", str(tmp_path / "ep.gif")])
    assert rc == 0
    text = capsys.readouterr().out
    assert "q_S" in text and (tmp_path / "ep.gif").stat().st_size > 0
    data = json.loads((out / "eval_model_oracle-bb.json").read_text())
    assert data["summary"]["episodes"] == 3 and len(data["episodes"]) == 3
    assert (out / "paths_model_oracle-bb.png").is_file()
    from gatevision.nav.robust import file_digest

    assert data["summary"]["model_digest"] == file_digest(out / "best.zip")  # what was evaluated (ship_weights reads it)
    assert data["summary"]["detector_digest"] is None  # the oracle's box: no detector read
    # the same policy reads the detector's box instead of the oracle's (same input layout)
    rc = nav_main(["eval", "--model", str(out / "best.zip"), "--features", "bbox", "--detector", detector,
                   "--image-size", "64", "--episodes", "2"])
    assert rc == 0
    assert json.loads((out / "eval_model_bbox.json").read_text())["summary"]["detector_digest"] == file_digest(detector)
    rc = nav_main(["eval", "--policy", "servo", "--features", "oracle-bb", "--episodes", "2",
                   "--out", str(tmp_path / "servo")])
    assert rc == 0 and (tmp_path / "servo" / "eval_servo_oracle-bb.json").is_file()
    assert nav_main(["eval", "--model", str(tmp_path / "nope.zip")]) == 2


def test_experiment_commands_run_and_aggregate(tmp_path, detector, capsys):
    out = tmp_path / "exp1"
    rc = nav_main(["experiment", "rewards", "--rewards", "complex", "velocity", "--seeds", "2", "--steps", "64",
                   "--preset", "tiny", "--episodes", "1", "--out", str(out), "--no-progress"])
    assert rc == 0
    results = json.loads((out / "results.json").read_text())
    assert set(results) == {"complex", "velocity"} and results["complex"]["seeds"] == 2
    assert (out / "report.md").is_file() and (out / "outcomes.png").is_file()
    assert "| complex | 2 |" in capsys.readouterr().out
    rc = nav_main(["experiment", "features", "--features", "oracle-bb", "bbox", "--detector", detector,
                   "--image-size", "64", "--seeds", "1", "--steps", "32", "--preset", "tiny", "--episodes", "1",
                   "--out", str(tmp_path / "exp2"), "--no-progress"])
    assert rc == 0
    assert set(json.loads((tmp_path / "exp2" / "results.json").read_text())) == {"oracle-bb", "bbox"}


def test_evaluation_takes_a_typed_target_and_a_training_config_alike():
    from gatevision.features.registry import get_feature
    from gatevision.nav.env import NavEnvConfig
    from gatevision.nav.evaluate import EvalTarget, evaluate_policy, servo_policy
    from gatevision.nav.train import NavTrainConfig

    cfg = NavTrainConfig(features="oracle-bb").with_env(episode_steps=400)
    target = EvalTarget(spec=get_feature("oracle-bb"), env=NavEnvConfig(image_size=None, oracle=True, episode_steps=400))
    assert EvalTarget.of(cfg) == target and EvalTarget.of(target) is target
    by_cfg = evaluate_policy(servo_policy(1), cfg, episodes=2, seed=11, n_envs=1)["episodes"]
    by_target = evaluate_policy(servo_policy(1), target, episodes=2, seed=11, n_envs=1)["episodes"]
    assert by_cfg == by_target and len(by_cfg) == 2
    with pytest.raises(TypeError, match="EvalTarget or a NavTrainConfig"):
        EvalTarget.of({"features": "bbox"})


def test_cnn_pool_halves_the_cnn_input_and_travels_with_the_controller(tmp_path, capsys):
    from gatevision.features.extractors import NatureCNN
    from gatevision.nav.sb3 import load_controller

    cnn = NatureCNN(72, pool=2)
    image = torch.zeros(1, 3, 72, 72)
    image[0, 0, 0, 0] = 1.0  # one bright pixel: its 2x2 block's mean is 0.25
    pooled = cnn.pool(image)
    assert pooled.shape == (1, 3, 36, 36) and pooled[0, 0, 0, 0] == pytest.approx(0.25) and pooled.sum() == 0.25
    assert cnn.fc[0].in_features == NatureCNN(36).fc[0].in_features  # the convolutions see a 36 px image
    for size, pool in ((64, 3), (64, 2), (72, 0)):  # does not divide, leaves < 36 px, not a factor
        with pytest.raises(ValueError, match="pool"):
            NatureCNN(size, pool=pool)
    with pytest.raises(ValueError, match="cnn_pool / cnn_norm are for the conv features"):
        NavTrainConfig(features="bbox", cnn_pool=2)
    from gatevision.nav.experiments import ExperimentConfig

    with pytest.raises(ValueError, match="pool"):  # refused before any run of the grid starts
        ExperimentConfig(which="features", configs=("bbox", "conv"), image_size=96, cnn_pool=5)
    # end to end: train saves it in the policy, eval loads it without being told
    out = tmp_path / "conv"
    rc = nav_main(["train", "--features", "conv", "--cnn-pool", "2", "--image-size", "96", "--preset", "tiny",
                   "--steps", "32", "--episode-steps", "100", "--out", str(out), "--no-progress"])
    assert rc == 0
    capsys.readouterr()
    model, cfg = load_controller(out / "best.zip")
    assert cfg.cnn_pool == 2 and isinstance(model.policy.features_extractor.cnn.pool, torch.nn.AvgPool2d)
    assert not cfg.cnn_norm and isinstance(model.policy.features_extractor.cnn.fc[-1], torch.nn.ReLU)  # the paper's
    normed = NatureCNN(36, norm=True)
    assert isinstance(normed.fc[-1], torch.nn.Tanh) and isinstance(normed.fc[1], torch.nn.LayerNorm)
    features = normed(torch.rand(4, 3, 36, 36) * 1000.0)  # however large the input, the features stay bounded
    assert features.abs().max() <= 1.0 and features.shape == (4, 512)
    assert nav_main(["eval", "--model", str(out / "best.zip"), "--episodes", "1"]) == 0


def test_critic_warmup_freezes_the_actor_and_trains_the_critic(tmp_path, capsys):
    """--ppo.critic-warmup: an actor copied by --init-from does not move while the warm-up
    lasts (every update of a run shorter than it), the critic does; after it the actor learns."""
    from gatevision.nav.sb3 import actor_parameters, load_controller

    base = ["train", "--features", "oracle-bb", "--preset", "tiny", "--steps", "128", "--episode-steps", "200",
            "--no-progress"]
    assert nav_main([*base, "--out", str(tmp_path / "x")]) == 0
    capsys.readouterr()
    start = tmp_path / "x" / "last.zip"
    for name, warmup in (("frozen", 128), ("half", 64)):
        assert nav_main([*base, "--out", str(tmp_path / name), "--init-from", str(start), "--critic", "privileged",
                         "--ppo.critic-warmup", str(warmup)]) == 0
        summary = json.loads(capsys.readouterr().out)
        # tiny preset: 2 envs x 16 steps per rollout, so 4 updates in 128 steps
        assert summary["critic_warmup"] == {"steps": warmup, "actor_frozen_updates": warmup // 32}
    src = load_controller(start)[0].policy
    frozen = load_controller(tmp_path / "frozen" / "last.zip")[0].policy
    half = load_controller(tmp_path / "half" / "last.zip")[0].policy
    assert all(torch.equal(a, b) for a, b in zip(actor_parameters(src), actor_parameters(frozen)))
    assert not all(torch.equal(a, b) for a, b in zip(actor_parameters(src), actor_parameters(half)))
    # the critic learned during the warm-up: its value head (copied from the start, same shape) moved
    assert "value_net.weight" not in summary["init_from"]["skipped"]
    assert not torch.equal(src.value_net.weight, frozen.value_net.weight)
    assert all(p.requires_grad for p in actor_parameters(frozen))
    with pytest.raises(ValueError, match="critic_warmup must be >= 0"):
        replace(TINY_PPO, critic_warmup=-1)
