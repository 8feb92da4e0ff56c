"""The paper-fidelity choices of issue 11, each against a hand-computed value."""

from __future__ import annotations

import numpy as np
import pytest

from gatevision.nav import rewards
from gatevision.nav.dynamics import VehicleParams
from gatevision.nav.env import GateNavEnv, NavEnvConfig


def fast_env(**kw) -> GateNavEnv:
    return GateNavEnv(**{"image_size": None, "oracle": True, "props": False, **kw})


def test_eq32_is_scaled_from_its_real_bounds_not_clipped():
    cfg = rewards.RewardConfig()
    lo, hi = rewards.form_bounds("complex", cfg)
    assert hi == pytest.approx(1.4 / 1.3) and lo == pytest.approx(-(0.8 / 1.2) * 1.4 / 1.3)  # -0.718, 1.077
    assert rewards.form_bounds("noangvel", cfg) == pytest.approx((-(0.8 / 1.2) * 1.2 / 1.1, 1.2 / 1.1))
    best = rewards.RewardTerms(r_px=1, r_py=1, r_pz=1, r_r=1, r_v=1, r_av=1, d_exp=1.0, d_lin=1.0)
    worst_v = rewards.RewardTerms(r_px=1, r_py=1, r_pz=1, r_r=1, r_v=-1, r_av=1, d_exp=1.0, d_lin=1.0)
    idle = rewards.RewardTerms(r_px=1, r_py=1, r_pz=1, r_r=1, r_v=0, r_av=1, d_exp=1.0, d_lin=1.0)
    for form in ("complex", "noangvel"):
        assert rewards.form_reward(form, best, cfg) == pytest.approx(1.0)   # the top of the range
        assert rewards.form_reward(form, worst_v, cfg) == pytest.approx(-1.0)  # the bottom
        # (b/(1+b) hi - lo) / (hi - lo) = 1/2: standing still at the best pose scores exactly 0
        assert rewards.form_reward(form, idle, cfg) == pytest.approx(0.0, abs=1e-12)
    rng = np.random.default_rng(0)
    for _ in range(200):  # any terms in their ranges stay in [-1, 1]
        t = rewards.RewardTerms(*rng.uniform(0, 1, 3), *rng.uniform(-1, 1, 3), d_exp=1.0, d_lin=1.0)
        assert -1 - 1e-12 <= rewards.form_reward("complex", t, cfg) <= 1 + 1e-12


def test_yaw_rate_sign_for_a_positive_yaw_action():
    env = fast_env()
    env.reset(seed=0, options={"start": (0.0, 0.0, -6.0, 0.0)})
    obs, *_ = env.step(np.array([0, 0, 0, 1.0], np.float32))  # w_y = +1: clockwise
    # first-order approach from rest to -1 rad/s (ccw-positive) over 0.2 s, time constant 0.5 s
    assert obs["imu"][5] == pytest.approx(-(1 - np.exp(-2.0 * 0.2)), rel=1e-5)
    assert obs["imu"][8] < 0  # the heading turns clockwise: yaw relative to the start falls
    assert obs["imu"][3] == 0 and obs["imu"][4] == 0  # roll and pitch rates held level


STEADY_SPEED = 1.25 * 2.0 / np.sqrt(2.0 ** 2 + 1.0 ** 2)
"""Full forward and full clockwise yaw: the thrust set point turns at w = 1 rad/s and the
velocity follows it with a first-order lag (k = 2 1/s), so in the steady circle |v| =
1.25 k / sqrt(k^2 + w^2) = 1.118 m/s, lagging the heading by atan(w / k) = 26.6 deg."""


@pytest.mark.parametrize("mode, expected", [("world", STEADY_SPEED * 1.0 * 2 * np.sin(0.1) / 0.2),
                                            ("body-difference", 0.0)])
def test_acceleration_in_a_steady_turn(mode, expected):
    """An accelerometer in a steady turn reads the centripetal |v| w (the chord over one 0.2 s
    decision: |v| 2 sin(w dt / 2) / dt = 1.116 m/s^2); the body-frame difference reads 0."""
    env = fast_env(imu_accel=mode)
    env.reset(seed=0, options={"start": (0.0, -0.5, -8.0, 0.0)})
    for _ in range(40):  # 8 s = 16 time constants: steady
        obs, *_ = env.step(np.array([1.0, 0, 0, 1.0], np.float32))
    assert np.linalg.norm(env.state.velocity) == pytest.approx(STEADY_SPEED, rel=1e-4)
    ax, ay, az = obs["imu"][:3]
    assert np.hypot(ax, ay) == pytest.approx(expected, abs=2e-3)
    assert abs(az) < 1e-6
    if mode == "world":
        assert ay < 0  # towards the centre of a clockwise circle: the body's right


def test_vehicle_box_axes_match_the_unity_box():
    # Unity (x right, y up, z forward) 0.30 x 0.12 x 0.24 m -> ours (x forward, y left, z up)
    assert VehicleParams().size == (0.24, 0.30, 0.12)
    env = fast_env()
    import pybullet as pb

    client = env.world.client
    body = pb.createMultiBody(baseCollisionShapeIndex=env._vehicle_probe, basePosition=[0, 0, -5],
                              physicsClientId=client)  # at yaw 0: body x forward = world x
    lo, hi = pb.getAABB(body, physicsClientId=client)
    np.testing.assert_allclose(np.subtract(hi, lo), (0.24, 0.30, 0.12), atol=0.05)
    assert np.argmax(np.subtract(hi, lo)) == 1  # widest across, not along


def test_start_presets_named_for_the_two_readings_of_the_paper():
    assert NavEnvConfig(start="paper").start == "unity"  # the legacy name
    text = fast_env(start="paper-text")
    for seed in range(12):
        obs, info = text.reset(seed=seed)
        assert obs["oracle"][0] == 0.0  # the paper's text: the gate is not in view at the start
        assert 4.9 - 1e-6 <= -info["gate_coords"][2] <= 6.9 + 1e-6
        assert 0.12 - 1e-6 <= -info["pose"][2] <= 1.0 + 1e-6
    unity = fast_env(start="unity")
    in_view = [unity.reset(seed=s)[0]["oracle"][0] > 0 for s in range(20)]
    assert 0 < sum(in_view) < 20  # the coin flip: facing the gate or turned 90 deg
    with pytest.raises(ValueError, match="paper-text"):
        NavEnvConfig(start="paper-txt")


@pytest.mark.parametrize("region, outcome", [("strict", "missed"), ("paper", "success")])
def test_success_region(region, outcome):
    """A straight pass 1.8 m right of the centre: outside the strict region (3.2/2 - 0.1 = 1.5
    m), inside the Unity project's 4.0 m wide target (2.0 m)."""
    env = fast_env(success_region=region)
    env.reset(seed=3, options={"start": (1.8, 0.0, -3.0, 0.0)})
    for _ in range(100):
        _, _, terminated, truncated, info = env.step(np.array([1.0, 0, 0, 0], np.float32))
        if terminated or truncated:
            break
    assert info["outcome"] == outcome
    with pytest.raises(ValueError, match="success_region"):
        NavEnvConfig(success_region="loose")


def test_paper_protocol_windows_and_r_bar():
    from gatevision.nav.evaluate import evaluate_paper_protocol, servo_policy
    from gatevision.nav.train import NavTrainConfig

    cfg = NavTrainConfig(features="oracle-bb", env=NavEnvConfig(episode_steps=300))  # 30-decision episodes: several per window
    result = evaluate_paper_protocol(servo_policy, cfg, runs=2, envs=3, steps=70, seed=7)
    s, eps = result["summary"], result["episodes"]
    for r in range(2):  # every env ran exactly 70 decisions, split over its episodes
        mine = [e for e in eps if e["run"] == r]
        assert sum(e["length"] for e in mine) == 3 * 70
        assert sum(e["outcome"] == "cut" for e in mine) <= 3
        # Eq. 25: the reward summed over the window and the envs, over the number of envs
        assert s["per_run"][r]["R_bar"] == pytest.approx(sum(e["return"] for e in mine) / 3, rel=1e-5)
        assert s["per_run"][r]["R_bar_eval"] == pytest.approx(sum(e["eval_sum"] for e in mine) / 3)
    assert s["R_bar"] == pytest.approx(np.mean([p["R_bar"] for p in s["per_run"]]))
    assert s["finished_episodes"] + s["cut_episodes"] == len(eps) and s["finished_episodes"] >= 6
    again = evaluate_paper_protocol(servo_policy, cfg, runs=2, envs=3, steps=70, seed=7)["summary"]
    assert again["R_bar"] == s["R_bar"]  # seeded: repeatable


def test_train_with_the_paper_protocol(tmp_path):
    from gatevision.nav.cli import main as nav_main

    out = tmp_path / "paper"
    rc = nav_main(["train", "--features", "oracle-bb", "--preset", "tiny", "--steps", "128", "--out", str(out),
                   "--episode-steps", "200", "--protocol", "paper", "--no-progress"])
    assert rc == 0
    import json

    history = json.loads((out / "eval_history.json").read_text())
    assert history and all(h["protocol"] == "paper" and h["score"] == h["R_bar"] for h in history)
    final = json.loads((out / "final_paper.json").read_text())
    assert final["runs"] == 5 and final["envs"] == 12 and final["window_steps"] == 200
    assert len(final["per_run"]) == 5


def test_squeezed_paper_camera_projects_a_known_point():
    """A point 10 m ahead and 5 m to the right: u = 0.5 + (5 / 10) / (2 tan(hfov / 2)). The
    paper's camera: tan(hfov / 2) = 16/9 tan(31 deg) = 1.0682 (hfov 93.78 deg) -> u = 0.7340;
    the square camera: tan(31 deg) = 0.6009 -> u = 0.9161. v is the same for both."""
    from gatevision.sim import CameraConfig, Pose, project

    paper = CameraConfig(sensor_aspect=16 / 9)
    square = CameraConfig()
    assert paper.hfov_deg == pytest.approx(93.78, abs=0.01) and square.hfov_deg == pytest.approx(62.0)
    assert paper.name == "paper" and square.name == "square"
    assert CameraConfig(render_width=1280, render_height=720).name == "paper"  # render 16:9 and rescale
    cam = Pose.from_yaw(np.zeros(3), 0.0)  # x forward, y left, z up
    point = np.array([[10.0, -5.0, 2.0]])
    (u, v), = project(point, cam, paper)[0]
    assert u == pytest.approx(0.5 + 0.5 / (2 * 16 / 9 * np.tan(np.radians(31))), abs=1e-9)
    assert u == pytest.approx(0.7340, abs=1e-4)
    (u2, v2), = project(point, cam, square)[0]
    assert u2 == pytest.approx(0.9161, abs=1e-4) and v2 == pytest.approx(v)
    assert v == pytest.approx(0.5 - 0.2 / (2 * np.tan(np.radians(31))), abs=1e-9)


def test_squeezed_render_matches_the_projection_and_the_rescaled_render():
    from conftest import iou
    from gatevision.datagen.scene import mask_box
    from gatevision.sim import CameraConfig, PoolWorld, Pose, project
    from gatevision.sim.geometry import look_rotation, rpy_matrix

    squeezed = CameraConfig(width=208, height=208, sensor_aspect=16 / 9)
    rescaled = CameraConfig(width=208, height=208, render_width=368, render_height=207)
    with PoolWorld(collisions=False) as world:
        centre = world.pool.gate_centre("A")
        world.set_gate(Pose.from_yaw(centre, 0.0))
        eye = centre + np.array([-6.0, 1.0, 0.0])
        yaw, elev = look_rotation(centre - eye)
        camera = Pose.from_matrix(eye, rpy_matrix(0.0, -elev, yaw))
        frame = world.render(camera, squeezed)
        assert frame.rgb.shape == (208, 208, 3)
        box = mask_box(frame.segmentation == world.gate_id)
        uv, _ = project(world.gate_corners(), camera, squeezed)
        assert iou(box, (*uv.min(axis=0), *uv.max(axis=0))) >= 0.95
        wide = mask_box(world.render(camera, rescaled).segmentation == world.gate_id)
        assert iou(box, wide) >= 0.93  # the same normalized box as rendering 16:9 and rescaling


def test_env_and_detector_cameras_must_agree(tmp_path):
    from gatevision.features.adapter import ObservationAdapter
    from gatevision.features.registry import get_feature
    from gatevision.tinyyolo import TinyYolo, TinyYoloConfig
    from gatevision.tinyyolo.export import export_onnx
    from gatevision.tinyyolo.runtime import GateDetector

    env = GateNavEnv(image_size=64, camera="paper", props=False)
    assert env.camera.hfov_deg == pytest.approx(93.78, abs=0.01)
    obs, _ = env.reset(seed=0)
    assert obs["image"].shape == (64, 64, 3)
    path = export_onnx(TinyYolo(TinyYoloConfig(input_size=64, width=0.25)).eval(), tmp_path / "square.onnx")
    assert GateDetector(path).camera == "square"  # the default
    with pytest.raises(ValueError, match="camera mismatch.*'square'.*'paper'"):
        ObservationAdapter(get_feature("bbox"), env.observation_space, str(path), camera="paper")
    paper = export_onnx(TinyYolo(TinyYoloConfig(input_size=64, width=0.25, camera="paper")).eval(),
                        tmp_path / "paper.onnx")
    assert GateDetector(paper).camera == "paper"
    ObservationAdapter(get_feature("bbox"), env.observation_space, str(paper), camera="paper")
    with pytest.raises(ValueError, match="unknown camera"):
        NavEnvConfig(camera="fisheye")
    env.close()


def test_the_dataset_camera_travels_into_the_detector(tmp_path, capsys):
    from gatevision.datagen.cli import main as datagen_main
    from gatevision.tinyyolo.cli import main as yolo_main
    from gatevision.tinyyolo.data import dataset_camera
    from gatevision.tinyyolo.runtime import GateDetector

    data = tmp_path / "paper_data"
    assert datagen_main(["--n", "6", "--test-n", "3", "--image-size", "96", "--camera", "paper", "--out", str(data),
                         "--no-progress"]) == 0
    assert dataset_camera(data) == "paper" and dataset_camera(tmp_path) is None
    out = tmp_path / "det"
    assert yolo_main(["--data", str(data), "--out", str(out), "--preset", "tiny", "--steps", "4",
                      "--checkpoint-every", "4", "--no-progress"]) == 0
    assert yolo_main(["export", "--weights", str(out / "best.pt"), "--out", str(tmp_path / "d.onnx")]) == 0
    capsys.readouterr()
    assert GateDetector(out / "best.pt").camera == "paper" and GateDetector(tmp_path / "d.onnx").camera == "paper"


def test_controllers_saved_before_the_accelerometer_option_keep_their_inputs():
    from gatevision.nav.train import NavTrainConfig

    old = NavTrainConfig().to_dict()
    old.update(old.pop("env"))  # the flat layout of configs saved before the env was embedded
    del old["imu_accel"]
    old = {k: v for k, v in old.items() if k in ("features", "detector", "box_noise", "dp_fc", "ppo", "seed", "critic",
                                                  "init_from", "protocol", "reward_form", "start", "image_size",
                                                  "episode_steps", "camera")}
    assert NavTrainConfig.from_dict(old).env_config().imu_accel == "body-difference"
    assert NavTrainConfig.from_dict(NavTrainConfig().to_dict()).env_config().imu_accel == "world"
