"""Can a distillation run's student fit its teacher's labels at all? Retrain its round-R student
(from its round-(R-1) student, on rounds 0..R, as the run did) for each number of epochs given,
and score the fit per kind of teacher decision (the servo's ``commit``, ``search`` and
``approach`` labels, told apart by their values) on round R (data it trained on) and on round
R+1 (the states the run's own round-R student drove into); for a ``bbox`` student also a
feed-forward probe on the same inputs (no memory). A fit that stays poor on the
training round itself however long it trains means labels the student's inputs cannot
explain (privileged information or the teacher's memory), not too little training.

    python scripts/distill_fit_check.py runs/exp2_episode/bbox/seed1 3 16   # epochs to retrain with (none: only the probe)

Writes RUN/fit_check_rR.json. Needs the run's data/ folder and student_round_*.zip of a run
with a servo teacher."""
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from gatevision.features.adapter import ObservationAdapter
from gatevision.features.registry import get_feature
from gatevision.nav import distill as D, sb3
from gatevision.nav.env import GateNavEnv, NavEnvConfig
from gatevision.nav.sb3 import action_mean_sequence
from gatevision.tinyyolo.runtime import GateDetector

KINDS = ("commit", "search", "approach")
DIMS = ("forward", "right", "up", "yaw")


def kinds(teacher: np.ndarray) -> dict[str, np.ndarray]:
    """The servo's decision kind per label: commit = [1, 0, 0, 0]; search = no forward and the
    search yaw (+-0.5); approach = the rest (``nav.servo.VisualServo``)."""
    commit = (teacher[:, 0] == 1) & (teacher[:, 2] == 0) & (teacher[:, 3] == 0)
    search = (teacher[:, 0] == 0) & (np.abs(np.abs(teacher[:, 3]) - 0.5) < 1e-6)
    return {"commit": commit, "search": search, "approach": ~commit & ~search}


def predict(policy, data: D.DaggerData, feat) -> tuple[np.ndarray, np.ndarray]:
    """The student's mean action and the teacher's on every recorded decision of ``data``."""
    means, targets = [], []
    h = policy.lstm_actor.hidden_size
    with torch.no_grad():
        for key in data.episodes():
            obs, mask = D._pad(feat(data, [key]))
            target = obs.pop("teacher_action")
            mean, _ = action_mean_sequence(policy, obs, (torch.zeros(1, 1, h), torch.zeros(1, 1, h)))
            means.append(mean.reshape(mask.shape[0], -1).numpy())
            targets.append(target[:, 0].numpy())
    return np.concatenate(means), np.concatenate(targets)


def score(policy, data: D.DaggerData, feat) -> dict:
    mean, target = predict(policy, data, feat)
    out = {"decisions": int(len(target)), "mse": float(((mean - target) ** 2).mean())}
    for name, m in kinds(target).items():
        if m.any():
            out[name] = {"share": float(m.mean()),
                         "mae": {d: float(np.abs(mean[m, i] - target[m, i]).mean()) for i, d in enumerate(DIMS)}}
    return out


def mlp_probe(train: tuple, tests: dict, seed: int = 0, steps: int = 6000) -> dict:
    """A feed-forward net (2 x 128, ReLU) on the same per-decision inputs of a ``bbox`` student
    (detector box, scaled IMU and depth), no memory, fitted by 6000 Adam steps of 256
    decisions: what the inputs can explain frame by frame."""
    from gatevision.features.sb3 import SENSOR_SCALE

    def flat(data, feat):
        xs, ys = [], []
        for key in data.episodes():
            e = feat(data, [key])[0]
            sensors = np.concatenate([e["imu"], e["depth"]], 1) * np.asarray(SENSOR_SCALE, dtype=np.float32)
            xs.append(np.concatenate([e["bbox"], sensors], 1))
            ys.append(e["teacher_action"])
        return torch.as_tensor(np.concatenate(xs)), torch.as_tensor(np.concatenate(ys))

    x, y = flat(*train)
    torch.manual_seed(seed)
    net = torch.nn.Sequential(torch.nn.Linear(x.shape[1], 128), torch.nn.ReLU(), torch.nn.Linear(128, 128),
                              torch.nn.ReLU(), torch.nn.Linear(128, 4))
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    gen = torch.Generator().manual_seed(seed)
    for _ in range(steps):
        i = torch.randint(0, len(x), (256,), generator=gen)
        loss = ((net(x[i]) - y[i]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    out = {}
    with torch.no_grad():
        for name, part in tests.items():
            xt, yt = flat(*part)
            mean, target = net(xt).numpy(), yt.numpy()
            out[name] = {"decisions": int(len(target)), "mse": float(((mean - target) ** 2).mean())}
            for kind, m in kinds(target).items():
                if m.any():
                    out[name][kind] = {"share": float(m.mean()), "mae": {d: float(np.abs(mean[m, i] - target[m, i]).mean())
                                                                         for i, d in enumerate(DIMS)}}
    return out


def main() -> None:
    run, R, epochs = Path(sys.argv[1]), int(sys.argv[2]), [int(e) for e in sys.argv[3:]]
    raw = json.loads((run / "distill_config.json").read_text())
    fields = {f.name for f in D.dataclasses.fields(D.DistillConfig)}
    cfg = D.DistillConfig(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in raw.items() if k in fields})
    size = cfg.image_size or GateDetector(cfg.detector).input_size
    env_cfg = NavEnvConfig(image_size=size, oracle=True, privileged=True, start=cfg.start, camera=cfg.camera)
    adapter = ObservationAdapter(get_feature(cfg.features), GateNavEnv.observation_space_for(env_cfg), cfg.detector,
                                 spinning=False, camera=cfg.camera)

    def load(path):
        m = sb3.build_model(D.student_train_config(cfg, size), D._SpaceEnv(adapter.observation_space, D._action_space()),
                            device="cpu")
        m.policy.load_state_dict(sb3.RecurrentPPO.load(path, device="cpu").policy.state_dict())
        return m

    def rounds(*idx):  # one DaggerData and one featurizer each: a featurizer's cache is keyed by position
        data = D.DaggerData(run / "data")
        data.rounds.extend(data.load(r) for r in idx)
        return data, D._Featurizer(adapter)

    train, last, nxt = rounds(*range(R + 1)), rounds(R), rounds(R + 1)
    own = load(run / f"student_round_{R:03d}.zip").policy
    out = {"run": str(run), "round": R, "run_student": {"round_R": score(own, *last), "round_R+1": score(own, *nxt)}}
    for e in epochs:
        m = load(run / f"student_round_{R - 1:03d}.zip")
        fit = D.train_student(m.policy, train[0], train[1], replace(cfg, epochs=e), R)
        out[f"epochs_{e}"] = {"losses": fit["losses"], "round_R": score(m.policy, *last),
                              "round_R+1": score(m.policy, *nxt)}
        print(e, json.dumps(out[f"epochs_{e}"]), flush=True)
    if cfg.features == "bbox":
        out["mlp_probe"] = mlp_probe(train, {"round_R": last, "round_R+1": nxt})
    (run / f"fit_check_r{R}.json").write_text(json.dumps(out, indent=1) + "\n")
    for name, res in [("run", out["run_student"])] + [(k, v) for k, v in out.items() if k.startswith(("epochs_", "mlp"))]:
        for part in ("round_R", "round_R+1"):
            r = res[part]
            cells = "  ".join(f"{k} {r[k]['share']:.2f}: " + " ".join(f"{r[k]['mae'][d]:.2f}" for d in DIMS)
                              for k in KINDS if k in r)
            print(f"{name:10s} {part:9s} mse {r['mse']:.4f}  {cells}")


if __name__ == "__main__":
    main()
