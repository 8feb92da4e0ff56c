"""Navigation env speed: decisions/s for one env without image, with the 416 camera, and for
2 envs in subprocesses (same run, same machine).

    python benchmarks/nav_speed.py --json benchmarks/results/nav.json

Issue targets: >= 1000 decisions/s without image, >= 40 decisions/s with the 416 camera per core.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from gatevision.nav.env import GateNavEnv


def _single(n: int, **kw) -> float:
    env = GateNavEnv(**kw)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (n, 4)).astype(np.float32)
    t = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    rate = n / (time.perf_counter() - t)
    env.close()
    return rate


def _subproc(n: int, n_envs: int, **kw) -> float:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec = make_vec_env(GateNavEnv, n_envs=n_envs, env_kwargs=kw, vec_env_cls=SubprocVecEnv)
    vec.reset()
    rng = np.random.default_rng(0)
    t = time.perf_counter()
    for _ in range(n // n_envs):
        vec.step(rng.uniform(-1, 1, (n_envs, 4)).astype(np.float32))
    rate = (n // n_envs) * n_envs / (time.perf_counter() - t)
    vec.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=4000, help="decisions without image")
    parser.add_argument("--n-image", type=int, default=300, help="decisions with the camera")
    parser.add_argument("--json", default="benchmarks/results/nav.json")
    args = parser.parse_args()
    res = {
        "no_image_1env": _single(args.n, image_size=None, oracle=True),
        "image416_1env": _single(args.n_image, image_size=416),
        "no_image_2env_subproc": _subproc(args.n, 2, image_size=None, oracle=True),
        "image416_2env_subproc": _subproc(args.n_image, 2, image_size=416),
    }
    res = {k: round(v, 1) for k, v in res.items()}
    res["subproc_speedup_image"] = round(res["image416_2env_subproc"] / res["image416_1env"], 2)
    for k, v in res.items():
        print(f"{k}: {v}")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
