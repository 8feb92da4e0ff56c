"""Why a ``conv`` student does not learn: the scale of its activations after distillation
against the same network freshly built (same seed), on two recorded episodes of its run.

    python scripts/conv_student_activations.py runs/conv_probe [--json out.json]

Prints, for the trained and the fresh network: the CNN's 512 features (mean, max, share of
zeros), the Data-Processing output (mean, max, spread over frames) and the LSTM's input
pre-activations (mean |W x|): pre-activations of tens saturate the LSTM's gates, so no
gradient reaches the CNN (docs/RESULTS.md, Exp. 2 "Session 12").
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch
from stable_baselines3.common.preprocessing import preprocess_obs

from gatevision.features.adapter import ObservationAdapter
from gatevision.nav import sb3 as nav_sb3
from gatevision.nav.distill import DaggerData, _action_space, _Featurizer, _pad, _SpaceEnv, chosen_student
from gatevision.nav.env import GateNavEnv


def stats(policy, obs) -> dict:
    ex = policy.features_extractor
    flat = {k: v.reshape(-1, *v.shape[2:]) for k, v in obs.items()}
    pre = preprocess_obs(flat, policy.observation_space, normalize_images=policy.normalize_images)
    with torch.no_grad():
        image = pre["image"].permute(0, 3, 1, 2) if pre["image"].shape[-1] == 3 else pre["image"]
        cnn = ex.cnn(image)
        dp = ex(pre)
        gates = dp @ policy.lstm_actor.weight_ih_l0.T
    return {"cnn_mean": float(cnn.mean()), "cnn_max": float(cnn.max()), "cnn_zero_share": float((cnn == 0).float().mean()),
            "dp_mean": float(dp.mean()), "dp_max": float(dp.max()), "dp_std_over_frames": float(dp.std(0).mean()),
            "lstm_preactivation_abs_mean": float(gates.abs().mean())}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run", help="a `gatevision-nav distill --features conv` run folder")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    run = Path(args.run)
    model, cfg = nav_sb3.load_controller(chosen_student(run))
    if cfg.spec.vision != "conv":
        raise SystemExit(f"{run} holds a {cfg.features!r} student, not a conv one")
    data = DaggerData(run / "data")
    data.rounds.append(data.load(0))
    adapter = ObservationAdapter(cfg.spec, GateNavEnv.observation_space_for(cfg.env_config()), cfg.detector,
                                 camera=cfg.camera)
    obs, _ = _pad(_Featurizer(adapter)(data, data.episodes()[:2]))
    obs.pop("teacher_action")
    fresh = nav_sb3.build_model(cfg, _SpaceEnv(adapter.observation_space, _action_space()), device="cpu")
    out = {"run": str(run), "trained": stats(model.policy, obs), "fresh": stats(fresh.policy, obs)}
    print(json.dumps(out, indent=2))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
