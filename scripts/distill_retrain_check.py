"""Offline check of a distillation run's training: retrain its round-R student from its round-(R-1)
student on rounds 0..R (as the run did), with each ``loss_weighting``, and score each open-loop
(masked MSE against the teacher, and the vertical action of the first 5 decisions) on round
R+1's recorded states, the ones the run's own round-R student drove into; the run's own
round-R student is scored the same way, and the round-(R-1) student on rounds 0..R-1 (the fit
each retraining starts from).

    python scripts/distill_retrain_check.py runs/exp2_gated/bbox/seed0 3

Writes RUN/retrain_check_rR.json. Needs the run's data/ folder and student_round_*.zip."""
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from gatevision.nav import distill as D, sb3
from gatevision.nav.env import GateNavEnv, NavEnvConfig
from gatevision.features.adapter import ObservationAdapter  # noqa: E402
from gatevision.features.registry import get_feature
from gatevision.tinyyolo.runtime import GateDetector

run, R = Path(sys.argv[1]), int(sys.argv[2])
cfg = D.DistillConfig(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in json.loads((run / "distill_config.json").read_text()).items()
                         if k in {f.name for f in D.dataclasses.fields(D.DistillConfig)}})
size = cfg.image_size or GateDetector(cfg.detector).input_size
env_cfg = NavEnvConfig(image_size=size, oracle=True, privileged=True, start=cfg.start, camera=cfg.camera)
space = GateNavEnv.observation_space_for(env_cfg)
adapter = ObservationAdapter(get_feature(cfg.features), space, cfg.detector, spinning=False, camera=cfg.camera)

def load_student(path):
    m = sb3.build_model(D.student_train_config(cfg, size), D._SpaceEnv(adapter.observation_space, D._action_space()), device="cpu")
    m.policy.load_state_dict(sb3.RecurrentPPO.load(path, device="cpu").policy.state_dict())
    return m

def open_loop(policy, data, feat):
    """Masked MSE vs the teacher on every recorded episode of `data`, and the vertical action on the first 5 decisions."""
    from gatevision.nav.sb3 import action_mean_sequence
    errs, first_v, first_tv = [], [], []
    with torch.no_grad():
        for key in data.episodes():
            obs, mask = D._pad(feat(data, [key]))
            target = obs.pop("teacher_action")
            h = policy.lstm_actor.hidden_size
            mean, _ = action_mean_sequence(policy, obs, (torch.zeros(1, 1, h), torch.zeros(1, 1, h)))
            mean = mean.reshape(mask.shape[0], 1, -1)
            errs.append(float(((mean - target) ** 2).mean()))
            first_v.append(float(mean[:5, 0, 2].mean())); first_tv.append(float(target[:5, 0, 2].mean()))
    return {"mse_per_episode": float(np.mean(errs)), "vertical_first5": float(np.mean(first_v)), "teacher_vertical_first5": float(np.mean(first_tv))}

train = D.DaggerData(run / "data"); [train.rounds.append(train.load(r)) for r in range(R + 1)]
test = D.DaggerData(run / "data"); test.rounds.append(test.load(R + 1))
test_feat = D._Featurizer(adapter)  # test holds round R+1 as its round 0: never share a cache with train
seen = D.DaggerData(run / "data"); [seen.rounds.append(seen.load(r)) for r in range(R)]
out = {"run": str(run), "round": R, "run_student": open_loop(load_student(run / f"student_round_{R:03d}.zip").policy, test, test_feat),
       # the starting point: how well the round-(R-1) student fits the rounds it was trained on
       "previous_student_on_rounds_before": open_loop(load_student(run / f"student_round_{R - 1:03d}.zip").policy, seen, D._Featurizer(adapter))}
for w in ("chunk", "episode"):
    m = load_student(run / f"student_round_{R - 1:03d}.zip")
    # a featurizer per DaggerData: its cache is keyed by (round index in that data, episode)
    fit = D.train_student(m.policy, train, D._Featurizer(adapter), replace(cfg, loss_weighting=w), R)
    out[w] = {"losses": fit["losses"], **open_loop(m.policy, test, test_feat)}
    print(w, out[w], flush=True)
print(json.dumps(out, indent=1))
(run / f"retrain_check_r{R}.json").write_text(json.dumps(out, indent=1) + "\n")
