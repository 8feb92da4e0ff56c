"""The gate-navigation environment, its dynamics and rewards, and the visual-servo baseline.
Uses ``sim``; only ``gatevision.nav.train`` imports Stable-Baselines3."""

from gatevision.nav.dynamics import VehicleParams, VehicleState
from gatevision.nav.env import GateNavEnv, NavEnvConfig
from gatevision.nav.rewards import FORMS, RewardConfig

ENV_ID = "gatevision/GateNav-v0"

__all__ = ["VehicleParams", "VehicleState", "GateNavEnv", "NavEnvConfig", "FORMS", "RewardConfig", "ENV_ID"]
