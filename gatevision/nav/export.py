"""Parity of an exported pilot with its controller: one whole seeded episode driven by SB3's
``predict`` (deterministic, state carried), the pilot fed the same inputs step by step."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from gatevision.features.adapter import ObservationAdapter
from gatevision.nav.env import GateNavEnv


def check_parity(model_path: str | Path, pilot_path: str | Path, seed: int = 1000, detector: str | None = None,
                 max_decisions: int | None = None) -> dict:
    from gatevision.nav.sb3 import load_controller
    from gatevision.pilot import PilotPolicy

    model, cfg = load_controller(model_path)
    if detector:
        cfg = replace(cfg, detector=detector)
    pilot = PilotPolicy(pilot_path)
    env = GateNavEnv(cfg.env_config())
    adapter = ObservationAdapter(cfg.spec, env.observation_space, cfg.detector, camera=cfg.camera)
    obs, _ = env.reset(seed=seed)
    state, start, worst, n, done = None, np.array([True]), 0.0, 0, False
    try:
        while not done and (max_decisions is None or n < max_decisions):
            feats = adapter({k: v[None] for k, v in obs.items()})
            ref, state = model.predict(feats, state=state, episode_start=start, deterministic=True)
            got = pilot.step(feats, start)
            worst = max(worst, float(np.abs(got - ref).max()))
            start = np.array([False])
            obs, _, terminated, truncated, _ = env.step(ref[0])
            done = terminated or truncated
            n += 1
    finally:
        env.close()
    return {"decisions": n, "max_abs_diff": worst, "seed": seed}
