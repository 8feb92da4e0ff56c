"""Controller training with Stable-Baselines3 (sb3-contrib RecurrentPPO, LSTM): the only
module of ``nav`` that imports SB3."""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnvWrapper, VecNormalize
from torch import nn

from gatevision.features.adapter import BoxNoise, ObservationAdapter
from gatevision.features.extractors import NatureCNN, mlp
from gatevision.features.registry import FeatureSpec, get_feature
from gatevision.nav.env import GateNavEnv, NavEnvConfig


@dataclass(frozen=True)
class PPOConfig:
    """RecurrentPPO settings. Defaults: the paper's Table 3 (GPU/long runs)."""

    n_envs: int = 12
    """Parallel environments (agents)."""
    n_steps: int = 30
    """Steps per env per rollout (L_minibatch)."""
    n_minibatches: int = 4
    """Minibatches per rollout: batch size = n_envs * n_steps / n_minibatches."""
    n_epochs: int = 4
    learning_rate: float = 2.5e-4
    """Constant."""
    clip_range: float = 0.2
    gamma: float = 0.99
    gae_lambda: float = 0.95
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    lstm_hidden: int = 256
    """LSTM state size (paper: 256)."""
    normalize_reward: bool = False
    """Scale rewards by a running estimate of the return's std (SB3 VecNormalize, rewards
    only: the policy's inputs are untouched, so evaluation needs no statistics)."""
    total_steps: int = 10_000_000
    """Environment steps (decisions) in all envs together (paper: 24 h per model)."""
    eval_every: int = 50_000
    """Steps between evaluation + checkpoint (paper: 50 000)."""
    eval_episodes: int = 10
    """Seeded episodes per evaluation."""
    max_minutes: float | None = None
    """Stop after this much wall time (a final evaluation and checkpoint are kept)."""

    def __post_init__(self) -> None:
        for name in ("n_envs", "n_steps", "n_minibatches", "n_epochs", "lstm_hidden", "total_steps", "eval_every",
                     "eval_episodes"):
            if getattr(self, name) < 1:
                raise ValueError(f"PPOConfig.{name} must be >= 1, got {getattr(self, name)}")
        if (self.n_envs * self.n_steps) % self.n_minibatches:
            raise ValueError(f"n_envs * n_steps ({self.n_envs * self.n_steps}) must divide into "
                             f"{self.n_minibatches} minibatches")

    @property
    def batch_size(self) -> int:
        return self.n_envs * self.n_steps // self.n_minibatches


PPO_PRESETS = {
    "paper": PPOConfig(),
    "cpu": PPOConfig(n_envs=16, n_steps=128, n_minibatches=2, n_epochs=4, learning_rate=3e-4, lstm_hidden=64,
                     normalize_reward=True, total_steps=1_500_000, eval_every=100_000, eval_episodes=20,
                     max_minutes=30.0),
    "tiny": PPOConfig(n_envs=2, n_steps=16, n_minibatches=2, n_epochs=1, lstm_hidden=16, total_steps=128,
                      eval_every=64, eval_episodes=2),
}
"""``paper``: Table 3. ``cpu``: tuned for a 2-core machine (measured, README): sb3-contrib
runs the LSTM step by step over every sequence that holds an episode start, so its update
costs about n_epochs * n_minibatches / n_envs LSTM passes per sample: 16 in-process envs,
2 minibatches of 1024 and 4 epochs make it 4x cheaper than the paper's ratio; a 64-unit
LSTM; rewards normalized. ``tiny``: smoke tests."""


@dataclass(frozen=True)
class NavTrainConfig:
    features: str = "bbox"
    """Feature configuration (``gatevision-nav features`` lists them)."""
    detector: str | None = None
    """Detector file (.onnx or .pt) for detector-based features."""
    reward_form: str = "complex"
    start: str = "paper"
    image_size: int = 416
    """Camera image size when the features need images."""
    box_noise: BoxNoise = field(default_factory=BoxNoise)
    """Detector-error model applied to the oracle box (oracle-bb training)."""
    dp_fc: tuple[int, ...] | None = None
    """Override the feature configuration's Data-Processing FC layers."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    seed: int = 0
    episode_steps: int = 4000
    """L_episode (physics steps)."""

    def __post_init__(self) -> None:
        get_feature(self.features)
        NavEnvConfig(reward_form=self.reward_form, start=self.start, image_size=self.image_size)

    @property
    def spec(self) -> FeatureSpec:
        spec = get_feature(self.features)
        return replace(spec, dp_fc=tuple(self.dp_fc)) if self.dp_fc else spec

    def env_config(self) -> NavEnvConfig:
        spec = self.spec
        return NavEnvConfig(image_size=self.image_size if spec.needs_image else None, oracle=spec.vision == "oracle",
                            reward_form=self.reward_form, start=self.start, episode_steps=self.episode_steps)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "NavTrainConfig":
        d = dict(d)
        d["ppo"] = PPOConfig(**d["ppo"])
        d["box_noise"] = BoxNoise(**d["box_noise"])
        if d.get("dp_fc") is not None:
            d["dp_fc"] = tuple(d["dp_fc"])
        return cls(**d)


class FeatureVecEnv(VecEnvWrapper):
    """Applies the ObservationAdapter to a VecEnv's batched observations (one detector call
    per step for all envs), so the rollout buffer stores features, not images."""

    def __init__(self, venv, adapter: ObservationAdapter) -> None:
        super().__init__(venv, observation_space=adapter.observation_space)
        self.adapter = adapter

    def reset(self):
        return self.adapter(self.venv.reset())

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        for info in infos:  # SB3 keeps the last observation of an episode in the info
            if "terminal_observation" in info:
                single = {k: v[None] for k, v in info["terminal_observation"].items()}
                info["terminal_observation"] = {k: v[0] for k, v in self.adapter(single).items()}
        return self.adapter(obs), rewards, dones, infos


class GateExtractor(BaseFeaturesExtractor):
    """Vision Module + Data-Processing Module (Fig. 3-5) as an SB3 features extractor: the
    vision input (CNN on the image, or a flattened YOLO map through optional Vision-FC
    layers), the box, and the motion sensors concatenated, then the DP FC layers. Its
    ``features_dim`` comes from a dry pass over the observation space."""

    def __init__(self, observation_space: gym.spaces.Dict, vision_fc: tuple[int, ...] = (),
                 dp_fc: tuple[int, ...] = (64, 64, 64, 64)) -> None:
        super().__init__(observation_space, features_dim=1)
        self.cnn = None
        self.map_key = next((k for k in ("basic", "raw") if k in observation_space.spaces), None)
        vision_dim = 0
        if "image" in observation_space.spaces:
            shape = observation_space["image"].shape  # SB3 hands it channel-first (VecTransposeImage)
            self.cnn = NatureCNN(int(shape[1] if shape[0] == 3 else shape[0]))
            self.vision_fc, vision_dim = mlp(vision_fc, self.cnn.out_dim)
        elif self.map_key:
            self.vision_fc, vision_dim = mlp(vision_fc, int(observation_space[self.map_key].shape[0]))
        else:
            self.vision_fc = nn.Identity()
        self.has_bbox = "bbox" in observation_space.spaces
        in_dim = vision_dim + (5 if self.has_bbox else 0) + 10
        self.dp, out_dim = mlp(dp_fc, in_dim)
        self._features_dim = out_dim
        # sensor scaling to about unit range: accel /5 m/s^2, rates /1 rad/s, angles /180 deg, depth /5 m
        self.register_buffer("sensor_scale", torch.tensor([0.2] * 3 + [1.0] * 3 + [1 / 180.0] * 3 + [0.2]))

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        parts = []
        if self.cnn is not None:
            image = obs["image"].permute(0, 3, 1, 2) if obs["image"].shape[-1] == 3 else obs["image"]
            parts.append(self.vision_fc(self.cnn(image)))
        elif self.map_key:
            parts.append(self.vision_fc(obs[self.map_key]))
        if self.has_bbox:
            parts.append(obs["bbox"])
        parts.append(torch.cat([obs["imu"], obs["depth"]], dim=1) * self.sensor_scale)
        return self.dp(torch.cat(parts, dim=1))


def _make_env(env_cfg: NavEnvConfig, seed: int):
    def factory():
        env = Monitor(GateNavEnv(env_cfg), info_keywords=("outcome",))
        env.reset(seed=seed)
        return env

    return factory


def make_vec_env(cfg: NavTrainConfig, n_envs: int, seed: int, subprocess: bool = True) -> FeatureVecEnv:
    env_cfg = cfg.env_config()
    factories = [_make_env(env_cfg, seed + i) for i in range(n_envs)]
    venv = SubprocVecEnv(factories) if subprocess and n_envs > 1 else DummyVecEnv(factories)
    probe = GateNavEnv(env_cfg)
    adapter = ObservationAdapter(cfg.spec, probe.observation_space, cfg.detector, box_noise=cfg.box_noise, seed=seed)
    probe.close()
    return FeatureVecEnv(venv, adapter)


def build_model(cfg: NavTrainConfig, venv, tensorboard: str | None = None, device: str = "auto"):
    from sb3_contrib import RecurrentPPO

    p = cfg.ppo
    spec = cfg.spec
    policy_kwargs = dict(features_extractor_class=GateExtractor,
                         features_extractor_kwargs=dict(vision_fc=tuple(spec.vision_fc), dp_fc=tuple(spec.dp_fc)),
                         lstm_hidden_size=p.lstm_hidden, net_arch=dict(pi=[], vf=[]), n_lstm_layers=1)
    return RecurrentPPO("MultiInputLstmPolicy", venv, n_steps=p.n_steps, batch_size=p.batch_size, n_epochs=p.n_epochs,
                        learning_rate=p.learning_rate, clip_range=p.clip_range, gamma=p.gamma, gae_lambda=p.gae_lambda,
                        ent_coef=p.ent_coef, vf_coef=p.vf_coef, max_grad_norm=p.max_grad_norm, seed=cfg.seed,
                        policy_kwargs=policy_kwargs, tensorboard_log=tensorboard, device=device, verbose=0)


class _Progress(BaseCallback):
    """tqdm progress, the wall-time limit, periodic evaluation with best/last checkpoints."""

    def __init__(self, cfg: NavTrainConfig, out: Path, start_steps: int, progress: bool) -> None:
        super().__init__()
        self.cfg, self.out = cfg, out
        self.start_time = time.perf_counter()
        self.next_eval = (start_steps // cfg.ppo.eval_every + 1) * cfg.ppo.eval_every
        self.bar = None
        self.history: list[dict] = []
        hist = out / "eval_history.json"
        if hist.exists():
            self.history = json.loads(hist.read_text())
        self.best = max((h["score"] for h in self.history), default=-np.inf)
        self.progress = progress
        self.timed_out = False

    def _on_training_start(self) -> None:
        if self.progress:
            from tqdm import tqdm

            self.bar = tqdm(total=self.cfg.ppo.total_steps, initial=self.num_timesteps, unit="step",
                            desc=f"nav {self.cfg.features}", dynamic_ncols=True)

    def _on_step(self) -> bool:
        if self.bar:
            self.bar.update(self.num_timesteps - self.bar.n)  # tqdm redraws at most every 0.1 s
        limit = self.cfg.ppo.max_minutes
        if limit is not None and time.perf_counter() - self.start_time > limit * 60:
            self.timed_out = True
            return False
        if self.num_timesteps >= self.next_eval:
            self.next_eval += self.cfg.ppo.eval_every
            self.evaluate()
        return True

    def evaluate(self) -> dict:
        from gatevision.nav.evaluate import evaluate_policy, model_policy

        self.model.save(self.out / "last.zip")
        metrics = evaluate_policy(model_policy(self.model), self.cfg, episodes=self.cfg.ppo.eval_episodes,
                                  seed=10_000, n_envs=2)["summary"]
        metrics["steps"] = int(self.num_timesteps)
        # success over ALL episodes (q_S of Eq. 27 leaves timeouts out of |T|, so a policy that
        # stalls in 9 of 10 episodes and passes once has q_S = 1)
        metrics["score"] = metrics["success_rate"] + 1e-3 * metrics["mean_eval_reward"]
        self.history.append(metrics)
        (self.out / "eval_history.json").write_text(json.dumps(self.history, indent=2) + "\n")
        if metrics["score"] > self.best:
            self.best = metrics["score"]
            self.model.save(self.out / "best.zip")
        self.logger.record("eval/q_S", metrics["q_S"])
        self.logger.record("eval/success_rate", metrics["success_rate"])
        self.logger.record("eval/mean_reward", metrics["mean_reward"])
        self.logger.record("eval/mean_eval_reward", metrics["mean_eval_reward"])
        if self.bar:
            self.bar.write(f"step {self.num_timesteps}: success {metrics['success_rate']:.2f} (q_S {metrics['q_S']:.2f} "
                           f"q_M {metrics['q_M']:.2f} q_E {metrics['q_E']:.2f}) q_C {metrics['q_C']:.2f} "
                           f"reward {metrics['mean_reward']:.2f}")
        return metrics

    def _on_training_end(self) -> None:
        if self.bar:
            self.bar.close()


def train_controller(cfg: NavTrainConfig, out: str | Path, *, resume: bool = False, overwrite: bool = False,
                     progress: bool = True, device: str = "auto") -> dict:
    """Train a controller; writes best.zip, last.zip, eval_history.json, nav_config.json, tb/."""
    from sb3_contrib import RecurrentPPO

    out = Path(out)
    if (out / "last.zip").exists() and not (resume or overwrite):
        raise FileExistsError(f"{str(out)!r} already holds a controller run; pass --resume to continue it "
                              f"or --overwrite to start again")
    if overwrite and not resume:
        for name in ("last.zip", "best.zip", "eval_history.json"):
            (out / name).unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    if resume and (out / "nav_config.json").exists():
        saved = NavTrainConfig.from_dict(json.loads((out / "nav_config.json").read_text()))
        if saved.features != cfg.features:
            raise ValueError(f"--resume: {str(out)!r} trains {saved.features!r}, not {cfg.features!r}")
    (out / "nav_config.json").write_text(json.dumps(cfg.to_dict(), indent=2) + "\n")
    # Without images an env step costs ~0.5 ms: in-process envs beat subprocesses (IPC costs
    # more than the step; measured 2x) and torch may use the cores for the update. With
    # images (rendering ~30 ms) the envs go to subprocesses and torch keeps one thread.
    subprocess = cfg.spec.needs_image
    torch.set_num_threads(1 if subprocess else max(1, os.cpu_count() or 1))
    venv = make_vec_env(cfg, cfg.ppo.n_envs, seed=cfg.seed, subprocess=subprocess)
    if cfg.ppo.normalize_reward:
        venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=cfg.ppo.gamma)
    if resume and (out / "last.zip").exists():
        model = RecurrentPPO.load(out / "last.zip", env=venv, device=device, tensorboard_log=str(out / "tb"))
    else:
        model = build_model(cfg, venv, tensorboard=str(out / "tb"), device=device)
    callback = _Progress(cfg, out, model.num_timesteps, progress)
    start = time.perf_counter()
    start_steps = model.num_timesteps
    try:
        model.learn(total_timesteps=max(cfg.ppo.total_steps - model.num_timesteps, 1), callback=callback,
                    reset_num_timesteps=False, tb_log_name="run")
        elapsed = time.perf_counter() - start  # training only: the final evaluation is not counted
        final = callback.evaluate()
    finally:
        venv.close()
    summary = {"steps": int(model.num_timesteps), "minutes": elapsed / 60,
               "steps_per_s": (model.num_timesteps - start_steps) / elapsed, "stopped_by_time_limit": callback.timed_out,
               "final": final, "best_score": callback.best, "out": str(out)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    return summary
