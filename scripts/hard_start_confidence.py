"""What the servo sees on hard-start episodes: the detector's confidence and the oracle's
view, decision by decision (the check behind docs/RESULTS.md's "why the hard start times out").

    python scripts/hard_start_confidence.py --seeds 100004 100040 [--detector runs/main/detector/detector.onnx]
"""

from __future__ import annotations

import argparse

import numpy as np

from gatevision.features.batch import DetectorFeaturizer
from gatevision.features.registry import get_feature
from gatevision.nav.env import GateNavEnv, NavEnvConfig
from gatevision.nav.servo import VisualServo


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, nargs="+", required=True, help="episode seeds")
    p.add_argument("--detector", default="runs/main/detector/detector.onnx")
    p.add_argument("--start", default="hard")
    args = p.parse_args(argv)
    env = GateNavEnv(NavEnvConfig(image_size=256, start=args.start, oracle=True))
    featurize = DetectorFeaturizer(get_feature("bbox"), args.detector, 256)
    servo = VisualServo()
    for seed in args.seeds:
        obs, info = env.reset(seed=seed)
        servo.reset()
        conf, seen, done = [], [], False
        while not done:
            box = featurize(obs["image"][None])["bbox"][0]
            conf.append(float(box[0]))
            seen.append(bool(obs["oracle"][0] > 0.5))
            obs, _, terminated, truncated, info = env.step(servo(box, float(obs["depth"][0])))
            done = terminated or truncated
        c = np.array(conf)
        print(f"seed {seed}: {info['outcome']} after {len(c)} decisions; detector confidence max {c.max():.2f}; "
              f"decisions with the gate in the oracle's view (15 m range): {int(np.sum(seen))}")
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
