"""The gate-navigation environment, its dynamics and rewards, the visual-servo baseline,
controller training, distillation and evaluation. Uses ``sim`` and ``features``; only
``gatevision.nav.sb3`` (and ``gatevision.features.sb3``) import Stable-Baselines3.

Importing this package registers the env as ``gatevision/GateNav-v0``."""

import gymnasium

from gatevision.nav.dynamics import VehicleParams, VehicleState
from gatevision.nav.env import GateNavEnv, NavEnvConfig
from gatevision.nav.rewards import FORMS, RewardConfig

ENV_ID = "gatevision/GateNav-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="gatevision.nav.env:GateNavEnv",
                       max_episode_steps=NavEnvConfig().max_decisions)

__all__ = ["VehicleParams", "VehicleState", "GateNavEnv", "NavEnvConfig", "FORMS", "RewardConfig", "ENV_ID"]
