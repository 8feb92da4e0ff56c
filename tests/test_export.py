"""The onboard pilot: ONNX export with explicit LSTM state equals SB3's predict over a whole
episode, GatePilot runs from a raw frame without SB3/gymnasium, eval --pilot == eval --model
episode by episode."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from gatevision.nav.cli import main as nav_main
from gatevision.nav.export import check_parity
from gatevision.nav.sb3 import build_model, export_pilot, make_vec_env, save_controller
from gatevision.nav.env import NavEnvConfig
from gatevision.nav.train import PPO_PRESETS, NavTrainConfig
from gatevision.tinyyolo import TinyYolo, TinyYoloConfig
from gatevision.tinyyolo.export import export_onnx


@pytest.fixture(scope="module")
def detector(tmp_path_factory):
    torch.manual_seed(0)
    return str(export_onnx(TinyYolo(TinyYoloConfig(input_size=64, width=0.125)),
                           tmp_path_factory.mktemp("det") / "tiny.onnx"))


def _controller(tmp_path, features, detector):
    cfg = NavTrainConfig(features=features, detector=detector, env=NavEnvConfig(image_size=64, episode_steps=300),
                         ppo=PPO_PRESETS["tiny"])
    venv = make_vec_env(cfg, n_envs=1, seed=0, subprocess=False)
    model = build_model(cfg, venv, device="cpu")
    with torch.no_grad():  # a policy that moves: bias the forward command
        model.policy.action_net.bias.copy_(torch.tensor([0.6, 0.0, 0.0, 0.1]))
    path = save_controller(model, tmp_path / f"{features}.zip", cfg)
    venv.close()
    return path


@pytest.mark.parametrize("features", ["bbox", "basic-bb", "oracle-bb"])
def test_pilot_parity_over_an_episode(tmp_path, detector, features):
    model = _controller(tmp_path, features, detector)
    info = export_pilot(model, tmp_path / "pilot.onnx")
    assert info["inputs"][-2:] == ["imu", "depth"]
    parity = check_parity(model, tmp_path / "pilot.onnx", seed=3)
    assert parity["decisions"] > 5  # a whole episode (or 30 decisions of 300 physics steps)
    assert parity["max_abs_diff"] <= 1e-5


def test_gate_pilot_from_a_frame_and_eval_agreement(tmp_path, detector, capsys):
    model = _controller(tmp_path, "bbox", detector)
    assert nav_main(["export", "--model", str(model), "--out", str(tmp_path / "pilot.onnx")]) == 0
    assert json.loads(capsys.readouterr().out)["parity"]["max_abs_diff"] <= 1e-5
    code = ("import sys; from gatevision.pilot import GatePilot; import numpy as np; "
            f"p = GatePilot({str(tmp_path / 'pilot.onnx')!r}, detector={detector!r}); "
            "a = p(np.zeros((480, 640, 3), np.uint8), np.zeros(9), 1.0); b = p(np.zeros((720, 1280, 3), np.uint8), "
            "np.zeros(9), 1.0); print(a.shape, bool(abs(a).max() <= 1)); "
            "print(any(m.split('.')[0] in ('stable_baselines3', 'sb3_contrib', 'gymnasium') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split("\n")
    assert out[0] == "(4,) True" and out[1] == "False"
    for flag, path, name in (("--model", model, "m"), ("--pilot", tmp_path / "pilot.onnx", "p")):
        assert nav_main(["eval", flag, str(path), "--episodes", "3", "--out", str(tmp_path / name), "--name", name]) == 0
    capsys.readouterr()
    ep_m = json.loads((tmp_path / "m" / "eval_m.json").read_text())["episodes"]
    ep_p = json.loads((tmp_path / "p" / "eval_p.json").read_text())["episodes"]
    assert [(e["seed"], e["outcome"], e["length"]) for e in ep_m] == [(e["seed"], e["outcome"], e["length"]) for e in ep_p]
    assert np.allclose([e["return"] for e in ep_m], [e["return"] for e in ep_p], atol=1e-4)
    with pytest.raises(ValueError, match="finite"):
        from gatevision.pilot import GatePilot

        GatePilot(tmp_path / "pilot.onnx", detector=detector)(np.zeros((64, 64, 3), np.uint8), [np.nan] * 9, 1.0)
    with pytest.raises(ValueError, match="imu must hold 9 values"):
        GatePilot(tmp_path / "pilot.onnx", detector=detector)(np.zeros((64, 64, 3), np.uint8), np.zeros(8), 1.0)
    with pytest.raises(ValueError, match="uint8"):  # a float frame in [0, 1] is refused, not cast to black
        GatePilot(tmp_path / "pilot.onnx", detector=detector)(np.full((64, 64, 3), 0.5), np.zeros(9), 1.0)
    assert nav_main(["eval", "--pilot", str(tmp_path / "nope.onnx")]) == 2
    assert nav_main(["export", "--model", str(model), "--out", str(model)]) == 2  # never over the controller
    assert Path(model).is_file() and capsys.readouterr().err.count("the controller itself") == 1
    # the escape reflex on the robot: the same frame again and again is a pinned vehicle
    pilot = GatePilot(tmp_path / "pilot.onnx", detector=detector, escape=True)
    frame = np.zeros((64, 64, 3), np.uint8)
    acts = [pilot(frame, np.zeros(9), 1.0) for _ in range(8)]
    assert acts[0][0] > 0.05 and all(a[0] > 0.05 for a in acts[:6])
    assert acts[6][0] == pytest.approx(-0.5) and acts[7][0] == pytest.approx(-0.5)  # backs off
    pilot.reset()
    assert np.allclose(pilot(frame, np.zeros(9), 1.0), acts[0])  # a new run: the policy's own action again
    # the star search on the robot: a full turn (the IMU's yaw angle) without a confident box
    from gatevision.reflex import StarConfig

    conf = float(pilot.detector(frame, outputs=("bbox",))["bbox"][0, 0])  # the untrained detector's
    assert conf < 0.95
    pilot = GatePilot(tmp_path / "pilot.onnx", detector=detector, star=StarConfig(threshold=0.96))
    imu = np.zeros(9)
    acts = []
    for k in range(37):
        imu[8] = -10.0 * k
        acts.append(pilot(frame, imu, 1.7))
    assert pilot.reflex.star.active and acts[36][0] == 1.0 and acts[36][2] == pytest.approx(-1.0)  # a leg, down
    from gatevision.nav.evalrun import suite_controllers

    named = suite_controllers([str(tmp_path / "pilot.onnx") + "+escape"], detector, None)
    assert list(named) == ["pilot:pilot+escape"] and named["pilot:pilot+escape"][2] == str(tmp_path / "pilot.onnx")


def test_eval_with_other_features_falls_back_to_the_shipped_detector():
    """`eval --model teacher --features bbox` without --detector reads the shipped detector's
    box (the teacher's own config has none: it was trained on the oracle box)."""
    from gatevision import weights
    from gatevision.nav.evalrun import EvalRequest, resolve

    assert {"teacher", "detector"} <= set(weights.available()), "the checkout ships the teacher and the detector"
    r = resolve(EvalRequest(model="teacher", features="bbox"))
    assert r.cfg.features == "bbox" and r.cfg.detector == str(weights.path("detector"))
    servo = resolve(EvalRequest(policy="servo", features="bbox"))
    assert servo.cfg.detector == str(weights.path("detector"))
    own = resolve(EvalRequest(model="teacher"))
    assert own.cfg.features == "oracle-bb"
