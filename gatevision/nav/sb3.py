"""The one door to Stable-Baselines3 / sb3-contrib: vectorized envs, building, saving,
loading and warm-starting RecurrentPPO controllers, the training callback, and the
recurrent policy's forward pass over whole sequences (for distillation).

A controller ``.zip`` is SB3's own file plus one extra member, ``gatevision.json``: the
training config (features, env options, PPO settings) and, when rewards were normalized,
the ``VecNormalize`` statistics. So a ``.zip`` alone is enough to evaluate, export or
continue it (``load_controller``)."""

from __future__ import annotations

import json
import time
import zipfile
from pathlib import Path

import numpy as np
import torch
from sb3_contrib import RecurrentPPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

from gatevision.features.adapter import ObservationAdapter
from gatevision.features.sb3 import AsymmetricLstmPolicy, FeatureVecEnv, GateExtractor
from gatevision.nav.env import GateNavEnv, NavEnvConfig
from gatevision.weights import SHIPPED_PREFIX

META_NAME = "gatevision.json"
"""The member of a controller .zip that holds its config and normalization statistics."""
CRITICS = ("shared", "privileged")


def rewrite_meta(path: str | Path, **config_updates) -> None:
    """Change fields of the config inside a controller .zip (e.g. point it at a shipped
    detector); the zip is rebuilt next to it and renamed over it."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp.zip")
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == META_NAME:
                meta = json.loads(data)
                meta["config"].update(config_updates)
                data = json.dumps(meta, indent=2, default=float).encode()
            dst.writestr(item, data)
    tmp.replace(path)


def _make_env(env_cfg: NavEnvConfig, seed: int):
    def factory():
        env = Monitor(GateNavEnv(env_cfg), info_keywords=("outcome",))
        env.reset(seed=seed)
        return env

    return factory


def make_vec_env(cfg, n_envs: int, seed: int, subprocess: bool = True) -> FeatureVecEnv:
    """``n_envs`` envs of ``cfg`` (a NavTrainConfig) behind the features adapter: one
    detector call per step for all envs. Subprocesses (forkserver) when ``subprocess``."""
    env_cfg = cfg.env_config()
    factories = [_make_env(env_cfg, seed + i) for i in range(n_envs)]
    venv = SubprocVecEnv(factories) if subprocess and n_envs > 1 else DummyVecEnv(factories)
    space = GateNavEnv.observation_space_for(env_cfg)
    adapter = ObservationAdapter(cfg.spec, space, cfg.detector, box_noise=cfg.box_noise, seed=seed,
                                 privileged=cfg.critic == "privileged", camera=env_cfg.camera)
    return FeatureVecEnv(venv, adapter)


def normalize_rewards(venv, gamma: float) -> VecNormalize:
    """Scale rewards by a running estimate of the return's std (observations untouched)."""
    return VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=gamma)


def build_model(cfg, venv, tensorboard: str | None = None, device: str = "auto") -> RecurrentPPO:
    """A fresh RecurrentPPO for ``cfg``: the configuration's Vision + DP layers (Table 6) as
    the features extractor, an LSTM, linear action and value heads; with
    ``cfg.critic == 'privileged'`` the critic has its own extractor over privileged state."""
    p = cfg.ppo
    spec = cfg.spec
    extractor = dict(vision_fc=tuple(spec.vision_fc), dp_fc=tuple(spec.dp_fc))
    if cfg.cnn_pool != 1:  # left out at the paper's 1: the saved policy_kwargs of older controllers
        extractor["cnn_pool"] = cfg.cnn_pool
    if cfg.cnn_norm:
        extractor["cnn_norm"] = True
    policy_kwargs = dict(features_extractor_class=GateExtractor, features_extractor_kwargs=extractor,
                         lstm_hidden_size=p.lstm_hidden, net_arch=dict(pi=[], vf=[]), n_lstm_layers=1)
    policy = AsymmetricLstmPolicy if cfg.critic == "privileged" else "MultiInputLstmPolicy"
    return RecurrentPPO(policy, venv, n_steps=p.n_steps, batch_size=p.batch_size, n_epochs=p.n_epochs,
                        learning_rate=p.learning_rate, clip_range=p.clip_range, gamma=p.gamma, gae_lambda=p.gae_lambda,
                        ent_coef=p.ent_coef, vf_coef=p.vf_coef, max_grad_norm=p.max_grad_norm, seed=cfg.seed,
                        policy_kwargs=policy_kwargs, tensorboard_log=tensorboard, device=device, verbose=0)


def _find_vecnormalize(venv) -> VecNormalize | None:
    while venv is not None:
        if isinstance(venv, VecNormalize):
            return venv
        venv = getattr(venv, "venv", None)
    return None


def save_controller(model: RecurrentPPO, path: str | Path, cfg, extra: dict | None = None) -> Path:
    """``model.save(path)`` plus ``gatevision.json`` (config, VecNormalize statistics, extra)
    inside the same .zip; written to a temporary file and renamed (no half-written zips)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp.zip")
    model.save(tmp)
    meta = {"config": cfg.to_dict(), "num_timesteps": int(model.num_timesteps), **(extra or {})}
    norm = _find_vecnormalize(model.get_env())
    if norm is not None:
        rms = norm.ret_rms
        meta["vecnormalize"] = {"ret_mean": float(rms.mean), "ret_var": float(rms.var), "ret_count": float(rms.count),
                                "returns": norm.returns.tolist(), "clip_reward": norm.clip_reward,
                                "gamma": norm.gamma, "epsilon": norm.epsilon}
    with zipfile.ZipFile(tmp, "a") as z:
        z.writestr(META_NAME, json.dumps(meta, indent=2, default=float))
    tmp.replace(path)
    return path


def read_meta(path: str | Path) -> dict:
    """The ``gatevision.json`` of a controller .zip; for files from before it existed, the
    ``nav_config.json`` beside it. Raises FileNotFoundError naming what is missing."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"controller {str(path)!r} does not exist")
    try:
        with zipfile.ZipFile(path) as z:
            if META_NAME in z.namelist():
                return json.loads(z.read(META_NAME))
    except zipfile.BadZipFile:
        raise ValueError(f"controller {str(path)!r} is not a valid .zip (corrupt or not an SB3 model)") from None
    except ValueError as exc:  # a truncated or hand-edited gatevision.json
        raise ValueError(f"controller {str(path)!r}: its {META_NAME} is not readable JSON ({exc})") from None
    beside = path.parent / "nav_config.json"
    if beside.is_file():
        try:
            return {"config": json.loads(beside.read_text())}
        except ValueError as exc:
            raise ValueError(f"{str(beside)!r} (the config of controller {str(path)!r}) is not readable JSON ({exc})") from None
    raise FileNotFoundError(f"controller {str(path)!r} holds no {META_NAME} and no nav_config.json lies beside it: "
                            f"its features configuration is unknown")


def load_controller(path: str | Path, env=None, device: str = "cpu", **kwargs):
    """Load a controller .zip; returns ``(model, cfg)`` with its NavTrainConfig. A detector
    recorded in the config that no longer exists is looked up beside the .zip by its file
    name (how shipped weights travel: ``weights/controller_*.zip`` next to ``weights/detector.onnx``),
    then as a path relative to the .zip's folder or one above it (a main-job student's
    ``runs/main/detector/detector.onnx``, ``cliconf.resolve_relative``)."""
    from dataclasses import replace

    from gatevision.nav.train import NavTrainConfig

    meta = read_meta(path)
    cfg = NavTrainConfig.from_dict(meta["config"])
    if cfg.detector and cfg.detector.startswith(SHIPPED_PREFIX):  # a shipped controller reads a shipped detector
        from gatevision import weights

        cfg = replace(cfg, detector=str(weights.path(cfg.detector[len(SHIPPED_PREFIX):])))
    elif cfg.detector and not Path(cfg.detector).is_file():
        from gatevision.cliconf import resolve_relative

        beside = Path(path).parent / Path(cfg.detector).name
        if beside.is_file():  # else the features adapter names the missing file (or --detector replaces it)
            cfg = replace(cfg, detector=str(beside))
        else:  # a path relative to the folder the run's command ran in (the main job's runs/main/...)
            cfg = replace(cfg, detector=resolve_relative(cfg.detector, path))
    model = RecurrentPPO.load(path, env=env, device=device, **kwargs)
    return model, cfg


def restore_vecnormalize(venv: VecNormalize, path: str | Path) -> bool:
    """Put the reward-normalization statistics saved in ``path`` back into ``venv``."""
    stats = read_meta(path).get("vecnormalize")
    if stats is None:
        return False
    venv.ret_rms.mean, venv.ret_rms.var, venv.ret_rms.count = stats["ret_mean"], stats["ret_var"], stats["ret_count"]
    if len(stats["returns"]) == venv.num_envs:
        venv.returns = np.asarray(stats["returns"], dtype=np.float64)
    return True


def init_from(model: RecurrentPPO, path: str | Path) -> dict:
    """Copy every parameter of the controller in ``path`` whose name and shape match into
    ``model`` (a distilled student's actor into a fresh, maybe privileged-critic, model).
    Returns the copied and the skipped names; refuses when the actor does not match."""
    source = RecurrentPPO.load(path, device="cpu").policy.state_dict()
    target = model.policy.state_dict()
    copied, skipped = [], []
    for name, value in source.items():
        if name in target and target[name].shape == value.shape:
            target[name] = value.clone()
            copied.append(name)
        else:
            skipped.append(name)
    actor = [n for n in target if n.startswith(("pi_features_extractor.", "lstm_actor.", "action_net."))]
    missing = [n for n in actor if n not in copied]
    if missing:
        raise ValueError(f"--init-from {str(path)!r}: its actor does not match this configuration (e.g. {missing[0]}); "
                         f"it was trained for other features, LSTM size or CNN options")
    model.policy.load_state_dict(target)
    return {"copied": copied, "skipped": skipped}


def action_mean_sequence(policy: BasePolicy, obs: dict[str, torch.Tensor], state: tuple[torch.Tensor, torch.Tensor]
                         ) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
    """The actor's deterministic action (the Gaussian's mean, before clipping) over a batch
    of sequences: ``obs`` values (T, B, ...) all within episodes (state reset at t = 0 by
    passing zeros), ``state`` (h, c) of shape (1, B, H). The same computation as
    RecurrentPPO's ``predict(deterministic=True)`` stepped one decision at a time (tested)."""
    t, b = next(iter(obs.values())).shape[:2]
    flat = {k: v.reshape(t * b, *v.shape[2:]) for k, v in obs.items()}
    features = BasePolicy.extract_features(policy, flat, policy.pi_features_extractor)
    hidden, state = policy.lstm_actor(features.reshape(t, b, -1), state)
    latent = policy.mlp_extractor.forward_actor(hidden)
    return policy.action_net(latent), state


def actor_parameters(policy) -> list[torch.nn.Parameter]:
    """The parameters that make the actor's action: its features extractor (shared with the
    critic when the policy shares one), LSTM, policy MLP, action head and log std."""
    modules = [policy.pi_features_extractor, policy.lstm_actor, policy.mlp_extractor.policy_net, policy.action_net]
    params = {id(p): p for m in modules for p in m.parameters()}
    if isinstance(getattr(policy, "log_std", None), torch.nn.Parameter):
        params[id(policy.log_std)] = policy.log_std
    return list(params.values())


class CriticWarmup(BaseCallback):
    """Freeze the actor (``actor_parameters``) until ``steps`` environment steps: the
    updates before then train the critic alone (``PPOConfig.critic_warmup``). Adam skips a
    parameter without a gradient, so a frozen parameter does not move at all."""

    def __init__(self, steps: int) -> None:
        super().__init__()
        self.steps = steps
        self.frozen = False
        self.frozen_updates = 0

    def _set(self, frozen: bool) -> None:
        for p in actor_parameters(self.model.policy):
            p.requires_grad_(not frozen)
        self.frozen = frozen

    def _on_training_start(self) -> None:
        if self.num_timesteps < self.steps:
            self._set(True)

    def _on_rollout_start(self) -> None:
        if self.frozen and self.num_timesteps >= self.steps:
            self._set(False)

    def _on_rollout_end(self) -> None:
        self.frozen_updates += self.frozen  # the update that follows this rollout

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        if self.frozen:
            self._set(False)


class TrainingCallback(BaseCallback):
    """tqdm progress, the wall-time limit, periodic evaluation with best/last checkpoints."""

    def __init__(self, cfg, out: Path, start_steps: int, progress: bool, evaluate) -> None:
        super().__init__()
        self.cfg, self.out = cfg, out
        self.evaluate_fn = evaluate
        self.start_time = time.perf_counter()
        self.next_eval = (start_steps // cfg.ppo.eval_every + 1) * cfg.ppo.eval_every
        self.bar = None
        self.history: list[dict] = []
        hist = out / "eval_history.json"
        if hist.exists():
            try:
                self.history = json.loads(hist.read_text())
            except ValueError as exc:
                raise ValueError(f"{str(hist)!r} is not readable JSON ({exc}); the run cannot resume its "
                                 f"model selection: remove the file, or start again with --overwrite") from None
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
        save_controller(self.model, self.out / "last.zip", self.cfg)
        metrics = self.evaluate_fn(self.model)
        metrics["steps"] = int(self.num_timesteps)
        self.history.append(metrics)
        (self.out / "eval_history.json").write_text(json.dumps(self.history, indent=2) + "\n")
        if metrics["score"] > self.best:
            self.best = metrics["score"]
            save_controller(self.model, self.out / "best.zip", self.cfg)
        for key in ("q_S", "success_rate", "mean_reward", "mean_eval_return", "mean_eval_reward_per_step"):
            self.logger.record(f"eval/{key}", metrics[key])
        if self.bar:
            self.bar.write(f"step {self.num_timesteps}: success {metrics['success_rate']:.2f} (q_S {metrics['q_S']:.2f} "
                           f"q_M {metrics['q_M']:.2f} q_E {metrics['q_E']:.2f}) q_C {metrics['q_C']:.2f} "
                           f"reward {metrics['mean_reward']:.2f}")
        return metrics

    def _on_training_end(self) -> None:
        if self.bar:
            self.bar.close()


class _PilotModule(torch.nn.Module):
    """The actor of a recurrent policy as one step: (inputs..., h, c, episode_start) ->
    (action clipped to [-1, 1], h', c'); the state is zeroed where episode_start is 1,
    exactly as RecurrentPPO.predict(deterministic=True) does."""

    def __init__(self, policy, keys: list[str]) -> None:
        super().__init__()
        self.keys = keys
        self.extractor = policy.pi_features_extractor
        self.lstm = policy.lstm_actor
        self.head = policy.mlp_extractor.policy_net
        self.action_net = policy.action_net

    def forward(self, *args):
        *inputs, h, c, start = args
        obs = dict(zip(self.keys, inputs))
        if "image" in obs:  # SB3's preprocessing of an image space
            obs["image"] = obs["image"].float() / 255.0
        features = self.extractor(obs)
        keep = (1.0 - start).view(1, -1, 1)
        out, (h2, c2) = self.lstm(features.unsqueeze(0), (h * keep, c * keep))
        action = self.action_net(self.head(out[0]))
        return torch.clamp(action, -1.0, 1.0), h2, c2


def export_pilot(model_path: str | Path, out: str | Path, opset: int = 17) -> dict:
    """Write a controller .zip's actor as ONNX with its LSTM state as explicit inputs and
    outputs (dynamic batch) and the features configuration in the metadata; returns the
    input names and sizes. ``GatePilot`` runs it without SB3."""
    import onnx

    model, cfg = load_controller(model_path)
    policy = model.policy.eval()
    spaces = policy.observation_space.spaces
    keys = [k for k in ("bbox", "basic", "raw", "image", "imu", "depth") if k in spaces]
    module = _PilotModule(policy, keys).eval()
    hidden = policy.lstm_actor.hidden_size
    batch = 2
    dummies = []
    for k in keys:
        shape = spaces[k].shape
        if k == "image" and shape[0] == 3:
            shape = (shape[1], shape[2], 3)  # the pilot takes channel-last frames, like the camera
        dummies.append(torch.zeros(batch, *shape, dtype=torch.uint8 if k == "image" else torch.float32))
    state = torch.zeros(1, batch, hidden)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    names = keys + ["h", "c", "episode_start"]
    torch.onnx.export(module, (*dummies, state, state, torch.ones(batch)), str(out), input_names=names,
                      output_names=["action", "h_out", "c_out"], opset_version=opset, dynamo=False,
                      dynamic_axes={**{k: {0: "batch"} for k in keys}, "h": {1: "batch"}, "c": {1: "batch"},
                                    "episode_start": {0: "batch"}, "action": {0: "batch"}, "h_out": {1: "batch"},
                                    "c_out": {1: "batch"}})
    proto = onnx.load(str(out))
    onnx.checker.check_model(proto)
    recorded = read_meta(model_path)["config"].get("detector")
    if recorded and recorded.startswith(SHIPPED_PREFIX):  # a shipped controller's pilot names the shipped detector,
        from dataclasses import replace

        cfg = replace(cfg, detector=recorded)  # not this checkout's path to it (PilotPolicy resolves it)
    meta = {"producer": "gatevision", "kind": "pilot", "features": cfg.features, "inputs": json.dumps(keys),
            "lstm_hidden": str(hidden), "image_size": str(cfg.image_size), "detector": str(cfg.detector or ""),
            "config": json.dumps(cfg.to_dict())}
    for key, value in meta.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.save(proto, str(out))
    return {"onnx": str(out), "inputs": keys, "lstm_hidden": hidden, "features": cfg.features}
