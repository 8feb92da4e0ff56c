"""Controller training: the PPO settings (Table 3 and a CPU preset), the training config,
and ``train_controller`` (RecurrentPPO, LSTM). SB3 itself is behind ``gatevision.nav.sb3``."""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import torch

from gatevision.features.adapter import BoxNoise
from gatevision.features.registry import FeatureSpec, get_feature
from gatevision.nav.env import NavEnvConfig

SELECTION_SEED = 10_000
"""First episode seed of the evaluations during training (model selection); the final
evaluations of the CLI and the pipeline use other ranges (1000, 100 000), so a model is never
judged on the episodes it was selected on."""
FINAL_PAPER_SEED = 5_000_000
"""First seed of the paper protocol's final evaluation (apart from the selection seeds; its
windows use seeds up to FINAL_PAPER_SEED + 412 000, and the selection windows SELECTION_SEED
to SELECTION_SEED + 12 000)."""
PROTOCOLS = ("seeded", "paper")
SELECTION_REWARD_WEIGHT = 1e-3
"""Model-selection score = success rate (all episodes) + this x the mean Eq. 33 reward: the
reward only breaks ties between equal success rates (it is < 1 per step)."""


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
    critic_warmup: int = 0
    """Environment steps at the start of a run during which only the critic learns: the
    actor's parameters (its extractor, LSTM, action head and log std) are frozen and the
    rollouts are the starting actor's. For an actor copied from a distilled student
    (``init_from``): its new critic otherwise steers the first updates with value
    estimates of noise. Not in the paper (0: off; the paper trains from scratch)."""

    def __post_init__(self) -> None:
        for name in ("n_envs", "n_steps", "n_minibatches", "n_epochs", "lstm_hidden", "total_steps", "eval_every",
                     "eval_episodes"):
            if getattr(self, name) < 1:
                raise ValueError(f"PPOConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.critic_warmup < 0:
            raise ValueError(f"PPOConfig.critic_warmup must be >= 0 steps, got {self.critic_warmup}")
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
"""``paper``: Table 3. ``cpu``: tuned for a 2-core machine (measured, docs/RESULTS.md): sb3-contrib
runs the LSTM step by step over every sequence that holds an episode start, so its update
costs about n_epochs * n_minibatches / n_envs LSTM passes per sample: 16 in-process envs,
2 minibatches of 1024 and 4 epochs make it 4x cheaper than the paper's ratio; a 64-unit
LSTM; rewards normalized. ``tiny``: smoke tests."""


@dataclass(frozen=True)
class NavTrainConfig:
    """A controller's training: its features, the env it trains in (``env``: every
    ``NavEnvConfig`` option, from the reward form and start preset to sensor noise, camera and
    the disturbances of ``nav.disturb``), PPO and model selection. Saved inside every
    controller ``.zip`` (``gatevision.json``), so evaluation and export rebuild the same env."""

    features: str = "bbox"
    """Feature configuration (``gatevision-nav features`` lists them)."""
    detector: str | None = None
    """Detector file (.onnx or .pt) for detector-based features."""
    env: NavEnvConfig = field(default_factory=NavEnvConfig)
    """The env (its ``image_size`` is used only when the features need images; ``oracle`` and
    ``privileged`` follow from the features and the critic). Its ``imu_accel`` defaults to
    'world'; controllers saved before that option read 'body-difference' (``from_dict`` fills
    that in), so they keep seeing the inputs they were trained on."""
    box_noise: BoxNoise = field(default_factory=BoxNoise)
    """Detector-error model applied to the oracle box (oracle-bb training)."""
    dp_fc: tuple[int, ...] | None = None
    """Override the feature configuration's Data-Processing FC layers."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    seed: int = 0
    critic: str = "shared"
    """'shared': the critic reads what the actor reads (the paper); 'privileged': an asymmetric
    actor-critic whose critic reads the oracle box and the vehicle's gate-frame state."""
    init_from: str | None = None
    """Controller .zip whose matching parameters initialise the model (e.g. a distilled
    student's actor), before RL continues."""
    cnn_pool: int = 1
    """The built-in CNN's (``conv`` features) average pooling of the image before its
    convolutions: 1 is the paper's (the CNN reads the full image); 2 (256 -> 128 px) is a
    CPU-sized option (``NatureCNN``)."""
    cnn_norm: bool = False
    """The built-in CNN's features bounded by LayerNorm + tanh (``NatureCNN``'s ``norm``);
    False is the paper's. For ``conv`` features only."""
    protocol: str = "seeded"
    """Model selection during training: 'seeded' (``ppo.eval_episodes`` seeded episodes, best
    success rate) or 'paper' (Sec. 4.2: 200 test decisions in each of 12 envs, best average
    summed test reward R_bar of Eq. 25; at the end the best model is run 5 times with forced
    resets, ``final_paper.json``)."""

    def __post_init__(self) -> None:
        from gatevision.nav.sb3 import CRITICS

        get_feature(self.features)
        if self.env.image_size is None:
            raise ValueError("NavTrainConfig.env.image_size must be a size (it is dropped when the features need "
                             "no images)")
        if self.critic not in CRITICS:
            raise ValueError(f"unknown critic {self.critic!r}; known: {', '.join(CRITICS)}")
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"unknown protocol {self.protocol!r}; known: {', '.join(PROTOCOLS)}")
        if (self.cnn_pool != 1 or self.cnn_norm) and get_feature(self.features).vision != "conv":
            raise ValueError(f"cnn_pool / cnn_norm are for the conv features (the built-in CNN), not {self.features!r}")
        if self.cnn_pool != 1:
            from gatevision.features.extractors import NatureCNN

            NatureCNN(self.env.image_size, pool=self.cnn_pool)  # the pool must fit the image

    # the env fields every caller reads, by their old names
    start = property(lambda self: self.env.start)
    reward_form = property(lambda self: self.env.reward_form)
    image_size = property(lambda self: self.env.image_size)
    episode_steps = property(lambda self: self.env.episode_steps)
    camera = property(lambda self: self.env.camera)
    imu_accel = property(lambda self: self.env.imu_accel)

    def with_env(self, **fields) -> "NavTrainConfig":
        """A copy with some env fields replaced (``cfg.with_env(start="hard")``)."""
        return replace(self, env=replace(self.env, **fields))

    @property
    def spec(self) -> FeatureSpec:
        spec = get_feature(self.features)
        return replace(spec, dp_fc=tuple(self.dp_fc)) if self.dp_fc else spec

    def env_config(self) -> NavEnvConfig:
        spec = self.spec
        privileged = self.critic == "privileged"
        return replace(self.env, image_size=self.env.image_size if spec.needs_image else None,
                       oracle=spec.is_oracle or privileged, privileged=privileged)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "NavTrainConfig":
        """A saved config back (also those from before ``env`` was embedded: their flat
        reward_form / start / image_size / episode_steps / camera fields move into ``env``)."""
        from gatevision.cliconf import config_from_dict

        d = dict(d)
        d.pop("vecnormalize", None)
        env = dict(d.pop("env", {}))
        for key in ENV_KEYS_BEFORE_EMBEDDING:
            if key in d:
                env[key] = d.pop(key)
        env.setdefault("imu_accel", "body-difference")  # saved before the option: the old measurement
        d["env"] = env
        return config_from_dict(cls, d)


ENV_KEYS_BEFORE_EMBEDDING = ("reward_form", "start", "image_size", "episode_steps", "camera", "imu_accel")
"""The env fields NavTrainConfig held itself before it embedded a NavEnvConfig."""


def selection_metrics(model, cfg: NavTrainConfig) -> dict:
    """The periodic evaluation during training: ``cfg.ppo.eval_episodes`` seeded episodes
    from SELECTION_SEED, scored for model selection (success over ALL episodes: q_S of Eq. 27
    leaves timeouts out of |T|, so a policy that stalls in 9 of 10 episodes and passes once
    has q_S = 1)."""
    from gatevision.nav.evaluate import PAPER_PROTOCOL, evaluate_paper_protocol, evaluate_policy, model_policy

    if cfg.protocol == "paper":  # one 12 x 200 window; score = R_bar of the training reward
        metrics = evaluate_paper_protocol(lambda n: model_policy(model), cfg, runs=1, envs=PAPER_PROTOCOL["envs"],
                                          steps=PAPER_PROTOCOL["steps"], seed=SELECTION_SEED)["summary"]
        metrics.pop("per_run")
        metrics["score"] = metrics["R_bar"]
        return metrics
    metrics = evaluate_policy(model_policy(model), cfg, episodes=cfg.ppo.eval_episodes, seed=SELECTION_SEED,
                              n_envs=2)["summary"]
    metrics["score"] = metrics["success_rate"] + SELECTION_REWARD_WEIGHT * metrics["mean_eval_reward_per_step"]
    return metrics


def train_controller(cfg: NavTrainConfig, out: str | Path, *, resume: bool = False, overwrite: bool = False,
                     progress: bool = True, device: str = "auto", threads: int | None = None) -> dict:
    """Train a controller; writes best.zip, last.zip (each carrying its config and reward
    normalization statistics), eval_history.json, nav_config.json, tb/, summary.json.
    ``threads``: torch threads for the update (default: see below; a Ray task asks for 1)."""
    from gatevision.nav import sb3

    out = Path(out)
    if (out / "last.zip").exists() and not (resume or overwrite):
        raise FileExistsError(f"{str(out)!r} already holds a controller run; pass --resume to continue it "
                              f"or --overwrite to start again")
    resuming = resume and (out / "last.zip").exists()
    if resuming:
        saved = NavTrainConfig.from_dict(sb3.read_meta(out / "last.zip")["config"])
        _check_resume(saved, cfg, out)
    if cfg.init_from and not resuming and not Path(cfg.init_from).is_file():
        raise FileNotFoundError(f"--init-from {cfg.init_from!r} does not exist")
    if overwrite and not resume:  # only once the inputs are checked: a mistyped flag removes nothing
        for name in ("last.zip", "best.zip", "eval_history.json"):
            (out / name).unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    (out / "nav_config.json").write_text(json.dumps(cfg.to_dict(), indent=2) + "\n")
    # Without images an env step costs ~0.5 ms: in-process envs beat subprocesses (IPC costs
    # more than the step; measured 2x) and torch may use the cores for the update. With
    # images (rendering ~30 ms) the envs go to subprocesses and torch keeps one thread.
    subprocess = cfg.spec.needs_image
    saved_threads = torch.get_num_threads()
    torch.set_num_threads(threads or (1 if subprocess else max(1, os.cpu_count() or 1)))
    venv = sb3.make_vec_env(cfg, cfg.ppo.n_envs, seed=cfg.seed, subprocess=subprocess)
    if cfg.ppo.normalize_reward:
        venv = sb3.normalize_rewards(venv, cfg.ppo.gamma)
        if resuming:
            sb3.restore_vecnormalize(venv, out / "last.zip")
    init = None
    if resuming:
        model, _ = sb3.load_controller(out / "last.zip", env=venv, device=device, tensorboard_log=str(out / "tb"))
    else:
        model = sb3.build_model(cfg, venv, tensorboard=str(out / "tb"), device=device)
        if cfg.init_from:
            init = sb3.init_from(model, cfg.init_from)
    callback = sb3.TrainingCallback(cfg, out, model.num_timesteps, progress, lambda m: selection_metrics(m, cfg))
    warmup = sb3.CriticWarmup(cfg.ppo.critic_warmup)
    start = time.perf_counter()
    start_steps = model.num_timesteps
    try:
        model.learn(total_timesteps=max(cfg.ppo.total_steps - model.num_timesteps, 1), callback=[warmup, callback],
                    reset_num_timesteps=False, tb_log_name="run")
        elapsed = time.perf_counter() - start  # training only: the final evaluation is not counted
        final = callback.evaluate()
    finally:
        venv.close()
        torch.set_num_threads(saved_threads)
    summary = {"steps": int(model.num_timesteps), "minutes": elapsed / 60,
               "steps_per_s": (model.num_timesteps - start_steps) / elapsed, "stopped_by_time_limit": callback.timed_out,
               "final": final, "best_score": callback.best, "out": str(out)}
    if cfg.protocol == "paper":
        summary["paper_final"] = paper_final(out, cfg)
    if cfg.ppo.critic_warmup:
        summary["critic_warmup"] = {"steps": cfg.ppo.critic_warmup, "actor_frozen_updates": warmup.frozen_updates}
    if init is not None:
        summary["init_from"] = {"path": cfg.init_from, "copied": len(init["copied"]), "skipped": init["skipped"]}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    return summary


def paper_final(out: Path, cfg: NavTrainConfig) -> dict:
    """The paper's final evaluation: the best model (highest R_bar) run 5 times, 12 envs x 200
    decisions each from forced resets; written to ``final_paper.json``."""
    from gatevision.nav import sb3
    from gatevision.nav.evaluate import PAPER_PROTOCOL, evaluate_paper_protocol, model_policy

    best = out / "best.zip" if (out / "best.zip").exists() else out / "last.zip"
    model, _ = sb3.load_controller(best, device="cpu")
    result = evaluate_paper_protocol(lambda n: model_policy(model), cfg, seed=FINAL_PAPER_SEED, **PAPER_PROTOCOL)
    summary = {"model": str(best), **result["summary"]}
    (out / "final_paper.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    return summary


def _check_resume(saved: NavTrainConfig, cfg: NavTrainConfig, out: Path) -> None:
    """A resumed model keeps its saved network and hyper-parameters: refuse flags that would
    silently not apply (everything but the step budget, time limit and evaluation cadence)."""
    free = {"ppo.total_steps", "ppo.max_minutes", "ppo.eval_every", "ppo.eval_episodes", "init_from"}
    from gatevision.cliconf import nested_diff, same_path

    diffs = [k for k in nested_diff(saved.to_dict(), cfg.to_dict()) if k not in free
             and not (k == "detector" and same_path(saved.detector, cfg.detector, out / "last.zip"))]
    if diffs:
        raise ValueError(f"--resume: the run in {str(out)!r} was trained with other settings ({', '.join(diffs)}); "
                         f"resume with its own settings (see its nav_config.json) or start a new run")
