"""The navigation environment: API checks, dynamics, rewards at known states, outcomes."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import gatevision  # noqa: F401  (registers the env)
from gatevision.nav import GateNavEnv, NavEnvConfig, VehicleParams, VehicleState
from gatevision.nav import dynamics, rewards
from gatevision.nav.render import write_video
from gatevision.nav.servo import ServoConfig, VisualServo, run_servo_episode


def fast_env(**kw) -> GateNavEnv:
    return GateNavEnv(**{"image_size": None, "oracle": True, **kw})


def test_gymnasium_and_sb3_env_checkers():
    import gymnasium as gym
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("gatevision/GateNav-v0", image_size=32, oracle=True)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(GateNavEnv(image_size=32, oracle=True), warn=False)
    env.close()


def test_step_response_is_the_analytic_first_order_curve():
    p = VehicleParams()
    assert p.max_speed == pytest.approx(1.25)
    s = VehicleState(np.array([0.0, 0.0, -3.0]), 0.0, np.zeros(3), 0.0)
    turning = VehicleState(np.array([0.0, 0.0, -3.0]), 0.0, np.zeros(3), 0.0)
    action = np.array([1.0, 0.0, 0.0, 0.0])
    for k in range(1, 101):
        s = dynamics.step(s, action, p)
        turning = dynamics.step(turning, np.array([0.0, 0.0, 0.0, 1.0]), p)
        t = k * p.physics_dt
        # v(t) = 1.25 (1 - exp(-t / 0.5)); x(t) = 1.25 (t - 0.5 (1 - exp(-t / 0.5)))
        assert s.velocity[0] == pytest.approx(1.25 * (1 - np.exp(-2 * t)), rel=1e-9)
        assert s.position[0] == pytest.approx(1.25 * (t - 0.5 * (1 - np.exp(-2 * t))), rel=1e-9)
        assert turning.yaw_rate == pytest.approx(-1.0 * (1 - np.exp(-2 * t)), rel=1e-9)  # clockwise = -ccw
    assert s.velocity[0] == pytest.approx(1.25 * (1 - np.exp(-4)), rel=1e-9)  # at 2 s: 98% of the set point
    # lateral "right" and vertical "up" axes
    s = dynamics.step(VehicleState(np.array([0.0, 0.0, -3.0]), 0.0, np.zeros(3), 0.0), np.array([0, 1, 1, 0]), p)
    assert s.velocity[1] < 0 and s.velocity[2] > 0
    # above the surface: no thrust, falls back
    s = dynamics.step(VehicleState(np.array([0.0, 0.0, 0.2]), 0.0, np.zeros(3), 0.0), np.array([0, 0, 1, 0]), p)
    assert s.velocity[2] < 0


def test_rollout_equals_stepping():
    p = VehicleParams()
    s = VehicleState(np.array([1.0, 2.0, -2.0]), 0.3, np.array([0.2, -0.1, 0.05]), 0.4)
    a = np.array([0.7, -0.3, 0.2, 0.5])
    traj = dynamics.rollout(s, a, p, 10)
    for k in range(10):
        s = dynamics.step(s, a, p)
        np.testing.assert_allclose(traj.position[k], s.position, atol=1e-12)
        assert traj.yaw[k] == pytest.approx(s.yaw, abs=1e-12)


def test_reward_terms_at_known_values():
    cfg = rewards.RewardConfig()
    np.testing.assert_allclose(rewards.position_terms([0.8, 0.5, 2.0], cfg), [0.3, 0.3, 0.3], rtol=1e-12)
    np.testing.assert_allclose(rewards.position_terms([0, 0, 0], cfg), [1, 1, 1])
    np.testing.assert_allclose(rewards.position_terms([-1.6, 0, 0], cfg)[0], 0.09, rtol=1e-12)
    assert rewards.rotation_term(np.pi / 3) == pytest.approx(0.5)
    assert rewards.velocity_term([0, 0, 1.25], [0, 0, 5], 1.25) == pytest.approx(1.0)
    assert rewards.velocity_term([0.625, 0, 0], [0, 0, 5], 1.25) == pytest.approx(0.0)
    assert rewards.velocity_term([0, 0, -0.625], [0, 0, 5], 1.25) == pytest.approx(-0.5)
    assert rewards.angular_velocity_term(0.0, 0.0) == pytest.approx(1.0)
    expected = np.cos(np.pi * (np.tanh(0.5) - np.tanh(0.0)) / np.tanh(1.0))
    assert rewards.angular_velocity_term(np.pi / 2, 0.0) == pytest.approx(expected)
    assert rewards.exp_discount(0, 4000) == pytest.approx(1.0)
    assert rewards.exp_discount(2000, 4000) == pytest.approx(0.1)
    assert rewards.lin_discount(4000, 4000, cfg) == pytest.approx(0.5)
    t = rewards.RewardTerms(r_px=1, r_py=1, r_pz=1, r_r=1, r_v=1, r_av=1, d_exp=1.0, d_lin=1.0)
    assert rewards.success_reward(t, cfg) == pytest.approx(50 * (0.2 + 0.1))
    assert rewards.eval_reward(t) == pytest.approx(1.0)
    t = rewards.RewardTerms(r_px=0.5, r_py=0.3, r_pz=0.2, r_r=0.8, r_v=0.6, r_av=0.4, d_exp=0.5, d_lin=0.9)
    # Eq. 32 by hand: (0.6 + 0.2) / 1.2 * (0.8 + 0.2*0.4 + 0.1*0.2*0.8 + 0.2*0.8) / 1.3, scaled
    # from its bounds [-2/3 * 1.4/1.3, 1.4/1.3] to [-1, 1], then * D_exp
    raw = 0.8 / 1.2 * (0.8 + 0.08 + 0.016 + 0.16) / 1.3
    hi = 1.4 / 1.3
    lo = -2 / 3 * hi
    by_hand = (2 * (raw - lo) / (hi - lo) - 1) * 0.5
    assert rewards.form_reward("complex", t, cfg) == pytest.approx(by_hand)
    assert rewards.form_reward("position", t, cfg) == pytest.approx(0.25 * (0.5 + 0.3 + 0.2 + 0.8) * 0.5)
    assert rewards.form_reward("velocity", t, cfg) == pytest.approx(0.5 * (0.6 + 0.4) * 0.5)
    raw = 0.8 / 1.2 * (0.8 + 0.016 + 0.16) / 1.1
    hi = 1.2 / 1.1
    lo = -2 / 3 * hi
    assert rewards.form_reward("noangvel", t, cfg) == pytest.approx((2 * (raw - lo) / (hi - lo) - 1) * 0.5)
    neg = rewards.RewardTerms(r_px=0, r_py=0, r_pz=0, r_r=0, r_v=-1, r_av=0, d_exp=0.5, d_lin=1)
    assert rewards.form_reward("velocity", neg, cfg) == pytest.approx(-0.5)  # no discount on negatives
    with pytest.raises(ValueError, match="complex"):
        rewards.check_form("complex2")


def test_env_reports_the_terms_of_its_state():
    env = fast_env()
    env.reset(seed=1, options={"start": (0.8, 0.5, -2.0 - 0.0, 0.0)})
    _, reward, terminated, _, info = env.step(np.zeros(4, np.float32))
    terms = info["reward_terms"]
    # after one decision at rest the vehicle is still at (0.8, 0.5, -2): k_min on every axis
    np.testing.assert_allclose([terms["r_px"], terms["r_py"], terms["r_pz"]], [0.3, 0.3, 0.3], rtol=1e-6)
    assert terms["r_r"] == pytest.approx(np.cos(env.approach_yaw - env.state.yaw))
    assert terms["d_exp"] == pytest.approx(np.exp(10 * np.log(0.1) / 2000))
    assert info["eval_reward"] == pytest.approx(rewards.eval_reward(rewards.RewardTerms(**terms)))
    assert reward == pytest.approx(rewards.form_reward("complex", rewards.RewardTerms(**terms), env.config.reward))
    assert not terminated
    env.close()
    env.close()  # idempotent


def run(env, action, limit=200):
    for _ in range(limit):
        obs, r, terminated, truncated, info = env.step(np.asarray(action, np.float32))
        if terminated or truncated:
            return r, terminated, truncated, info
    return r, terminated, truncated, info


def test_outcomes_success_missed_emerged_collision_timeout():
    env = fast_env(props=False)
    env.reset(seed=2, options={"start": (0.0, 0.0, -3.0, 0.0)})
    r, terminated, _, info = run(env, [1, 0, 0, 0])
    assert terminated and info["outcome"] == "success" and r > 5  # R_success
    env.reset(seed=2, options={"start": (3.0, 0.0, -3.0, 0.0)})
    r, terminated, _, info = run(env, [1, 0, 0, 0])
    assert terminated and info["outcome"] == "missed" and r < -9
    env.reset(seed=2, options={"start": (0.0, 1.5, -3.0, 0.0)})
    r, terminated, _, info = run(env, [0, 0, 1, 0])
    assert terminated and info["outcome"] == "emerged" and r < -9
    # straight into the left post: collisions, -1 each, not terminal, the vehicle is stopped
    post_x = -(env.opening[0] / 2 - 0.039)
    env.reset(seed=2, options={"start": (post_x, 0.0, -2.0, 0.0)})
    collisions = 0
    for _ in range(30):
        _, r, terminated, truncated, info = env.step(np.array([1, 0, 0, 0], np.float32))
        collisions += info["collision"]
        assert not terminated
    assert collisions >= 10 and info["gate_coords"][2] < 0
    short = fast_env(props=False, episode_steps=50)
    short.reset(seed=0, options={"start": (0.0, 0.0, -4.0, 0.0)})
    _, terminated, truncated, info = run(short, [0, 0, 0, 0])
    assert truncated and not terminated and info["outcome"] == "timeout" and info["step"] == 50


def test_actions_are_checked_and_clipped():
    env = fast_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([np.nan, 0, 0, 0]))
    with pytest.raises(ValueError, match="4 values"):
        env.step(np.zeros(3))
    env.reset(seed=0, options={"start": (0.0, 0.0, -5.0, 0.0)})
    a = env.unwrapped.state.copy()
    env.step(np.array([5.0, 0, 0, 0]))
    b = env.state.position.copy()
    env.reset(seed=0, options={"start": (0.0, 0.0, -5.0, 0.0)})
    env.step(np.array([1.0, 0, 0, 0]))
    np.testing.assert_allclose(env.state.position, b)  # 5 is clipped to 1
    assert np.linalg.norm(b - a.position) == pytest.approx(1.25 * (0.2 - 0.5 * (1 - np.exp(-0.4))), rel=1e-6)


def test_seeding_repeats_episodes_and_starts_match_presets():
    def rollout(seed):
        env = GateNavEnv(image_size=24, oracle=True)
        obs, _ = env.reset(seed=seed)
        frames = [obs["image"].copy()]
        rng = np.random.default_rng(0)
        for _ in range(5):
            obs, *_ = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
            frames.append(obs["image"].copy())
        env.close()
        return np.stack(frames), obs["imu"]

    a, b, c = rollout(3), rollout(3), rollout(4)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])
    env = fast_env(start="hard")
    for seed in range(15):
        obs, info = env.reset(seed=seed)
        assert obs["oracle"][0] == 0.0  # the gate is not in view at t = 0
        assert 5.0 - 1e-6 <= -info["gate_coords"][2] <= 15.0 + 1e-6
    env = fast_env(start="unity")
    for seed in range(15):
        _, info = env.reset(seed=seed)
        assert 4.9 - 1e-6 <= -info["gate_coords"][2] <= 6.9 + 1e-6 + 1.0
        assert 0.0 <= -info["pose"][2] <= 1.0 + 1e-6


def test_observation_keys_sensors_and_render(tmp_path):
    env = GateNavEnv(image_size=48, oracle=True, render_mode="rgb_array", sensor_noise=False)
    obs, _ = env.reset(seed=5, options={"start": (0.0, 0.0, -4.0, 30.0)})
    assert obs["image"].shape == (48, 48, 3) and obs["image"].dtype == np.uint8
    assert obs["depth"][0] == pytest.approx(-env.state.position[2], abs=1e-6)
    obs, *_ = env.step(np.array([0, 0, 0, 1.0], np.float32))  # clockwise yaw
    assert obs["imu"][5] < 0 and obs["imu"][8] < 0  # ccw-positive yaw rate and yaw: both turn negative
    obs, *_ = env.step(np.array([1.0, 0, 0, 0], np.float32))
    assert obs["imu"][0] > 0  # forward acceleration
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    write_video([frame, env.render()], tmp_path / "ep.gif")
    assert (tmp_path / "ep.gif").stat().st_size > 0
    no_image = fast_env(oracle=False)
    obs, _ = no_image.reset(seed=0)
    assert set(obs) == {"imu", "depth"}
    with pytest.raises(ValueError, match="start preset"):
        NavEnvConfig(start="harder!")


def test_two_envs_in_one_process_and_in_subprocesses():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    a, b = fast_env(), fast_env()
    a.reset(seed=0)
    b.reset(seed=1)
    a.step(np.ones(4, np.float32))
    assert a.world.client != b.world.client
    vec = make_vec_env(GateNavEnv, n_envs=2, env_kwargs={"image_size": None, "oracle": True},
                       vec_env_cls=SubprocVecEnv, vec_env_kwargs={"start_method": "fork"})
    vec.reset()
    obs, rewards_, dones, infos = vec.step(np.zeros((2, 4), np.float32))
    assert obs["oracle"].shape == (2, 5) and len(infos) == 2
    vec.close()


def test_servo_baseline_passes_with_the_oracle():
    for start in ("unity", "hard"):
        env = fast_env(start=start)
        servo = VisualServo()
        outcomes = [run_servo_episode(env, servo, seed=s)["outcome"] for s in range(10)]
        assert outcomes.count("success") >= 9, (start, outcomes)


def test_sweep_search_finds_gates_beyond_sight_that_the_spin_never_reaches():
    """With the oracle box cut to 8 m (a short-sighted detector), on the hard starts more than 10 m
    from the gate: the spinning servo never sees the gate, the sweeping one (forward runs between
    turns) reaches it in some (2 of these 6; the oracle box has no sub-threshold confidence, so
    every run here is blind: straight on)."""
    env = fast_env(start="hard", oracle_max_range=8.0)
    spin, sweep = VisualServo(), VisualServo(ServoConfig(search="sweep"))
    far = [s for s in range(40) if -env.reset(seed=s)[1]["gate_coords"][2] > 10.0][:6]
    assert len(far) == 6
    got = {name: [run_servo_episode(env, servo, seed=s)["outcome"] for s in far]
           for name, servo in (("spin", spin), ("sweep", sweep))}
    assert got["spin"].count("success") == 0 and got["sweep"].count("success") >= 2, got
