"""Controller training throughput (env steps/s, rendering + detector + RecurrentPPO updates)
for several feature configurations in one run, same machine, same PPO settings.

    python benchmarks/nav_train_speed.py --detector weights/tinyyolo_cpu/detector.onnx \
        --json benchmarks/results/nav_train.json

Configurations that need images render 416x416 frames in subprocess envs; oracle-bb needs
none (in-process envs).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from gatevision.nav.train import PPO_PRESETS, NavTrainConfig, train_controller


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--detector", required=True)
    parser.add_argument("--features", nargs="+", default=["bbox", "basic-bb", "conv", "oracle-bb"])
    parser.add_argument("--envs", type=int, default=2)
    parser.add_argument("--n-steps", type=int, default=64)
    parser.add_argument("--rollouts", type=int, default=3)
    parser.add_argument("--image-size", type=int, default=416)
    parser.add_argument("--json", default="benchmarks/results/nav_train.json")
    args = parser.parse_args()
    ppo = replace(PPO_PRESETS["cpu"], n_envs=args.envs, n_steps=args.n_steps, n_minibatches=2,
                  total_steps=args.envs * args.n_steps * args.rollouts, eval_every=10**9, eval_episodes=1,
                  max_minutes=None)
    results = {"envs": args.envs, "n_steps": args.n_steps, "rollouts": args.rollouts, "image_size": args.image_size,
               "steps_per_s": {}}
    for name in args.features:
        from gatevision.nav.env import NavEnvConfig

        cfg = NavTrainConfig(features=name, detector=args.detector, ppo=ppo,
                             env=NavEnvConfig(image_size=args.image_size, episode_steps=400))
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            summary = train_controller(cfg, Path(tmp) / "run", progress=False)
            wall = time.perf_counter() - t
        results["steps_per_s"][name] = round(summary["steps_per_s"], 1)
        print(f"{name}: {summary['steps_per_s']:.1f} env steps/s while training ({wall:.0f} s incl. set-up)")
    base = results["steps_per_s"].get("bbox")
    if base:
        results["relative_to_bbox"] = {k: round(v / base, 2) for k, v in results["steps_per_s"].items()}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
