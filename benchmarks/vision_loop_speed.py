"""Vision-loop throughput: env decisions/s with camera images AND the detector in the loop
(one batched detector call per step for all envs), for 1 and 2 envs, before and after the
distillation issue's changes, in one run on one machine.

    python benchmarks/vision_loop_speed.py [--detector det.onnx] --json benchmarks/results/vision_loop.json

before: SB3 SubprocVecEnv (images pickled through the pipes), 416x416 renders downscaled to
        the detector's input, ONNX Runtime with its default thread pool (threads spin while idle);
after:  rollout.EnvPool (gymnasium AsyncVectorEnv, images in shared memory, no auto-reset),
        renders at the detector's input size, ONNX Runtime threads that sleep when idle.
Also: CPU time per decision of one env (rendering cost) at both sizes, to tell a loop that is
short of cores from one that is serialized.

Without --detector a randomly initialised detector of the ``cpu`` preset's shape (width 0.25,
256 input) is exported: throughput does not depend on the weights.
"""

from __future__ import annotations

import argparse
import json
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

from gatevision.features.adapter import ObservationAdapter
from gatevision.features.registry import get_feature
from gatevision.nav.env import GateNavEnv, NavEnvConfig


def _cpu_per_step(size: int, n: int) -> dict:
    env = GateNavEnv(image_size=size)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    r0, t = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
    for _ in range(n):
        _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 4))
        if term or trunc:
            env.reset()
    wall = time.perf_counter() - t
    r1 = resource.getrusage(resource.RUSAGE_SELF)
    env.close()
    cpu = r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime
    return {"steps_per_s": n / wall, "cpu_ms_per_step": 1000 * cpu / n, "cpu_over_wall": cpu / wall}


def _before(detector: str, n_envs: int, n: int) -> float:
    from gatevision.nav.sb3 import make_vec_env
    from gatevision.nav.train import NavTrainConfig

    from gatevision.nav.env import NavEnvConfig

    cfg = NavTrainConfig(features="bbox", detector=detector, env=NavEnvConfig(image_size=416, episode_steps=4000))
    venv = make_vec_env(cfg, n_envs=n_envs, seed=0, subprocess=n_envs > 1)
    venv.reset()
    rng = np.random.default_rng(0)
    for _ in range(3):
        venv.step(rng.uniform(-1, 1, (n_envs, 4)).astype(np.float32))
    t = time.perf_counter()
    steps = n // n_envs
    for _ in range(steps):
        venv.step(rng.uniform(-1, 1, (n_envs, 4)).astype(np.float32))
    rate = steps * n_envs / (time.perf_counter() - t)
    venv.close()
    return rate


def _after(detector: str, size: int, n_envs: int, n: int, spinning: bool = False) -> float:
    from gatevision.nav.rollout import EnvPool

    cfg = NavEnvConfig(image_size=size, episode_steps=4000)
    with EnvPool(cfg, n_envs, subprocess=n_envs > 1) as pool:
        adapter = ObservationAdapter(get_feature("bbox"), pool.observation_space, detector, spinning=spinning)
        obs, _ = pool.reset(list(range(n_envs)))
        rng = np.random.default_rng(0)
        steps = n // n_envs
        for k in range(3 + steps):
            if k == 3:
                t = time.perf_counter()
            adapter(obs)
            obs, _, term, trunc, _ = pool.step(rng.uniform(-1, 1, (n_envs, 4)).astype(np.float32))
            done = term | trunc
            if done.any():
                fresh, _ = pool.reset([None] * n_envs, done)
                for key in obs:
                    obs[key][done] = fresh[key][done]
        return steps * n_envs / (time.perf_counter() - t)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--detector", default=None, help="detector .onnx (default: random cpu-preset weights)")
    parser.add_argument("--n", type=int, default=400, help="decisions per measurement")
    parser.add_argument("--json", default="benchmarks/results/vision_loop.json")
    parser.add_argument("--ablation", action="store_true",
                        help="only the 2-env EnvPool loop at 256 and 416 with and without ONNX Runtime thread spinning")
    args = parser.parse_args()
    detector = args.detector
    if detector is None:
        import torch

        from gatevision.tinyyolo import TinyYolo, TinyYoloConfig
        from gatevision.tinyyolo.export import export_onnx

        torch.manual_seed(0)
        detector = str(export_onnx(TinyYolo(TinyYoloConfig(input_size=256, width=0.25)),
                                   Path(tempfile.mkdtemp()) / "cpu_shape.onnx"))
    from gatevision.tinyyolo.runtime import GateDetector

    size = GateDetector(detector).input_size
    if args.ablation:
        res = {f"2env_{s}_{'spinning' if spin else 'no_spin'}": _after(detector, s, 2, args.n, spinning=spin)
               for s in (size, 416) for spin in (True, False)}
        res = {k: round(v, 1) for k, v in res.items()}
        print(json.dumps(res, indent=2))
        out = Path(args.json).with_name(Path(args.json).stem + "_ablation.json")
        out.write_text(json.dumps(res, indent=2) + "\n")
        print(f"wrote {out}")
        return
    res = {"detector_input": size,
           "env_only_416": _cpu_per_step(416, args.n // 2), f"env_only_{size}": _cpu_per_step(size, args.n // 2),
           "before_1env": _before(detector, 1, args.n // 2), "before_2env": _before(detector, 2, args.n),
           "after_1env": _after(detector, size, 1, args.n), "after_2env": _after(detector, size, 2, args.n)}
    res["before_2env_over_1env"] = res["before_2env"] / res["before_1env"]
    res["after_2env_over_1env"] = res["after_2env"] / res["after_1env"]
    res["after_over_before_2env"] = res["after_2env"] / res["before_2env"]
    res = json.loads(json.dumps(res), parse_float=lambda x: round(float(x), 2))
    for k, v in res.items():
        print(f"{k}: {v}")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
