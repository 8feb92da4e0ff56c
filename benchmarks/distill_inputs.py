"""The training-input cost of a distillation run's recorded frames: the first pass over a
set of episodes (JPEG decode + the detector, batched ONNX) and a later pass (the cache: for a
pixel-reading student such as ``conv-bb``, decode only; for the others, nothing). Before the
cache kept a ``conv-bb`` student's box, every epoch paid the first pass.

    python benchmarks/distill_inputs.py runs/exp2_s13_conv/conv-bb/seed0 --episodes 20 \\
        --json benchmarks/results/distill_inputs.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from gatevision.features.adapter import ObservationAdapter
from gatevision.features.registry import get_feature
from gatevision.nav.distill import DaggerData, _Featurizer
from gatevision.nav.env import GateNavEnv, NavEnvConfig
from gatevision.tinyyolo.runtime import GateDetector


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run", help="a distill run folder (distill_config.json, data/round_000.npz)")
    p.add_argument("--episodes", type=int, default=20, help="recorded episodes timed (from round 0)")
    p.add_argument("--detector", default=None, help="override the run's detector path")
    p.add_argument("--json", default="benchmarks/results/distill_inputs.json")
    args = p.parse_args()
    if args.episodes < 1:
        raise SystemExit(f"--episodes must be >= 1, got {args.episodes}")
    run = Path(args.run)
    cfg = json.loads((run / "distill_config.json").read_text())
    data = DaggerData(run / "data")
    data.rounds.append(data.load(0))
    keys = data.episodes()[:args.episodes]
    frames = sum(len(data.episode(*k)["imu"]) for k in keys)
    detector = args.detector or cfg["detector"]
    size = cfg["image_size"] or GateDetector(detector).input_size
    env_cfg = NavEnvConfig(image_size=size, oracle=True, privileged=True)
    adapter = ObservationAdapter(get_feature(cfg["features"]), GateNavEnv.observation_space_for(env_cfg), detector,
                                 spinning=False)
    featurize = _Featurizer(adapter)
    t = time.perf_counter()
    featurize(data, keys)
    first = time.perf_counter() - t
    t = time.perf_counter()
    featurize(data, keys)
    later = time.perf_counter() - t
    out = {"run": str(run), "features": cfg["features"], "frames": frames, "first_pass_s": round(first, 3),
           "later_pass_s": round(later, 3), "first_ms_per_frame": round(1000 * first / frames, 3),
           "later_ms_per_frame": round(1000 * later / frames, 3), "ratio": round(first / max(later, 1e-9), 2)}
    print(f"{cfg['features']}: {frames} frames; first pass {out['first_ms_per_frame']} ms/frame (decode + detector), "
          f"later passes {out['later_ms_per_frame']} ms/frame: {out['ratio']}x")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
