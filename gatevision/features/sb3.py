"""The features' Stable-Baselines3 glue: the Vision + Data-Processing modules as an SB3
features extractor, the VecEnv wrapper that turns camera images into the configuration's
inputs once per step for all envs, and the recurrent policy with an optional privileged
(asymmetric) critic. ``gatevision.nav.sb3`` builds models from these; nothing else in
``features`` imports SB3."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from sb3_contrib.common.recurrent.policies import RecurrentMultiInputActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import VecEnvWrapper
from torch import nn

from gatevision.features.adapter import PRIVILEGED_KEYS, ObservationAdapter
from gatevision.features.extractors import NatureCNN, mlp

SENSOR_SCALE = (0.2,) * 3 + (1.0,) * 3 + (1 / 180.0,) * 3 + (0.2,)
"""Scales of [acceleration (3), angular velocity (3), rotation (3), depth] to about unit
range: accelerations /5 m/s^2 (a full-command step reaches 1.25 m/s in ~0.5 s, 2.5 m/s^2),
rates /1 rad/s (the yaw limit), angles /180 deg (their range), depth /5 m (the test range)."""
PRIVILEGED_SCALE = (1.0,) * 5 + (0.1,) * 3 + (0.8,) * 3 + (1.0,) * 3
"""Scales of the privileged critic's inputs: the oracle box (already in [0, 1]); gate
coordinates /10 m (the hard start's range); gate-frame velocity /1.25 m/s (full command);
sin, cos of the heading error and the yaw rate (rad/s) as they are."""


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


def map_scale(dim: int) -> float:
    """Scale of a flattened YOLO map (``basic``, ``raw``) at the policy's input: sqrt(5 /
    dim), so its squared norm (~3200 for a 4096-value ``basic`` map whose values are O(1))
    weighs about as much at the first layer as the 5-value box's. Unscaled, the box is 5 of
    4111 inputs and a student of the servo does not learn to use it (the 12-round DAgger
    loss stayed at 0.12 against the bbox student's 0.03, and its rollouts failed). A fixed
    constant (not a statistic), so a controller needs nothing beyond its weights."""
    return float(np.sqrt(5.0 / dim))


class GateExtractor(BaseFeaturesExtractor):
    """Vision Module + Data-Processing Module (Fig. 3-5) as an SB3 features extractor: the
    vision input (CNN on the image, or a flattened YOLO map through optional Vision-FC
    layers), the box, and the motion sensors concatenated, then the DP FC layers. Its
    ``features_dim`` comes from a dry pass over the observation space.

    ``privileged=True`` builds the critic's extractor of an asymmetric actor-critic: it reads
    the oracle box and the vehicle's state in the gate frame (``PRIVILEGED_KEYS``) on top of
    the sensors, and no camera input. The actor's extractor never reads those keys.
    ``cnn_pool``: the built-in CNN's average-pooling factor (``NatureCNN``; 1: the paper's);
    ``cnn_norm``: its bounded features (LayerNorm + tanh; off: the paper's)."""

    def __init__(self, observation_space: gym.spaces.Dict, vision_fc: tuple[int, ...] = (),
                 dp_fc: tuple[int, ...] = (64, 64, 64, 64), privileged: bool = False, cnn_pool: int = 1,
                 cnn_norm: bool = False) -> None:
        super().__init__(observation_space, features_dim=1)
        spaces = observation_space.spaces
        self.privileged = privileged
        self.cnn = None
        self.map_key = None
        vision_dim = 0
        if privileged:
            missing = [k for k in PRIVILEGED_KEYS if k not in spaces]
            if missing:
                raise ValueError(f"a privileged critic needs the observation keys {missing}: build the adapter with "
                                 f"privileged=True")
            self.vision_fc = nn.Identity()
            vision_dim = sum(int(np.prod(spaces[k].shape)) for k in PRIVILEGED_KEYS)
            if vision_dim != len(PRIVILEGED_SCALE):
                raise ValueError(f"privileged inputs have {vision_dim} values, expected {len(PRIVILEGED_SCALE)}")
            self.register_buffer("privileged_scale", torch.tensor(PRIVILEGED_SCALE))
            self.has_bbox = False
        else:
            self.map_key = next((k for k in ("basic", "raw") if k in spaces), None)
            if "image" in spaces:
                shape = observation_space["image"].shape  # SB3 hands it channel-first (VecTransposeImage)
                self.cnn = NatureCNN(int(shape[1] if shape[0] == 3 else shape[0]), pool=cnn_pool, norm=cnn_norm)
                self.vision_fc, vision_dim = mlp(vision_fc, self.cnn.out_dim)
            elif self.map_key:
                map_dim = int(observation_space[self.map_key].shape[0])
                self.vision_fc, vision_dim = mlp(vision_fc, map_dim)
                # the flattened map's total input energy matched to the box's (see MAP_SCALE)
                self.register_buffer("map_scale", torch.tensor(map_scale(map_dim)), persistent=False)
            else:
                self.vision_fc = nn.Identity()
            self.has_bbox = "bbox" in spaces
        in_dim = vision_dim + (5 if self.has_bbox else 0) + len(SENSOR_SCALE)
        self.dp, out_dim = mlp(dp_fc, in_dim)
        self._features_dim = out_dim
        self.register_buffer("sensor_scale", torch.tensor(SENSOR_SCALE))

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        parts = []
        if self.privileged:
            parts.append(torch.cat([obs[k].flatten(1) for k in PRIVILEGED_KEYS], dim=1) * self.privileged_scale)
        elif self.cnn is not None:
            image = obs["image"].permute(0, 3, 1, 2) if obs["image"].shape[-1] == 3 else obs["image"]
            parts.append(self.vision_fc(self.cnn(image)))
        elif self.map_key:
            parts.append(self.vision_fc(obs[self.map_key] * self.map_scale))
        if self.has_bbox:
            parts.append(obs["bbox"])
        parts.append(torch.cat([obs["imu"], obs["depth"]], dim=1) * self.sensor_scale)
        return self.dp(torch.cat(parts, dim=1))


class AsymmetricLstmPolicy(RecurrentMultiInputActorCriticPolicy):
    """RecurrentPPO's policy with separate actor and critic feature extractors: the actor's is
    the configuration's ``GateExtractor``, the critic's a privileged one
    (``GateExtractor(privileged=True)``) with the same DP layers, so its output size matches
    the critic LSTM's input. Actor and critic LSTMs are separate (sb3-contrib's default)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs["share_features_extractor"] = False
        self._extractors_made = 0
        super().__init__(*args, **kwargs)

    def make_features_extractor(self) -> BaseFeaturesExtractor:
        self._extractors_made += 1
        kwargs = dict(self.features_extractor_kwargs)
        if self._extractors_made > 1:  # the first is the actor's, the second the critic's (SB3's order)
            kwargs.update(privileged=True, vision_fc=())
            kwargs.pop("cnn_pool", None)
            kwargs.pop("cnn_norm", None)
        return self.features_extractor_class(self.observation_space, **kwargs)
