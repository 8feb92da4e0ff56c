"""The full onboard loop on ONE CPU thread: a 4:3 or 16:9 camera frame -> preprocessing ->
detector -> policy -> action, per stage p50/p99 latency and the loop rate, for the ``bbox``
and ``basic-bb`` pilots (issue target: >= 30 Hz).

    python benchmarks/onboard_loop.py [--detector weights/detector.onnx] \
        [--pilot bbox=weights/pilot_bbox.onnx --pilot basic-bb=...] --json benchmarks/results/onboard.json

Without files, a detector of the ``cpu`` preset's shape and pilots of the default sizes are
built with random weights (latency does not depend on the weights).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np


def _make_pilot(features: str, detector: str, folder: Path) -> str:
    import torch

    from gatevision.nav.sb3 import build_model, export_pilot, make_vec_env, save_controller
    from gatevision.nav.train import PPO_PRESETS, NavTrainConfig
    from gatevision.tinyyolo.runtime import GateDetector

    size = GateDetector(detector).input_size
    from gatevision.nav.env import NavEnvConfig

    cfg = NavTrainConfig(features=features, detector=detector, env=NavEnvConfig(image_size=size), ppo=PPO_PRESETS["cpu"])
    venv = make_vec_env(cfg, n_envs=1, seed=0, subprocess=False)
    torch.manual_seed(0)
    zip_path = save_controller(build_model(cfg, venv, device="cpu"), folder / f"{features}.zip", cfg)
    venv.close()
    return export_pilot(zip_path, folder / f"pilot_{features}.onnx")["onnx"]


def _measure(pilot_path: str, detector_path: str, frame: np.ndarray, n: int) -> dict:
    from gatevision.pilot import PilotPolicy
    from gatevision.tinyyolo.runtime import GateDetector

    det = GateDetector(detector_path, threads=1)
    policy = PilotPolicy(pilot_path, threads=1)
    from gatevision.features.registry import get_feature

    taps = get_feature(policy.features).detector_taps
    times = {"preprocess": [], "detector": [], "policy": [], "total": []}
    imu, depth = np.zeros((1, 9), np.float32), np.ones((1, 1), np.float32)
    for i in range(n + 10):
        t0 = time.perf_counter()
        x = det.preprocess(frame)
        t1 = time.perf_counter()
        out = det.run_preprocessed(x, taps)
        t2 = time.perf_counter()
        obs = {"imu": imu, "depth": depth, **{k: v.reshape(1, -1) for k, v in out.items()}}
        policy.step(obs, np.array([i == 0]))
        t3 = time.perf_counter()
        if i >= 10:
            for k, v in (("preprocess", t1 - t0), ("detector", t2 - t1), ("policy", t3 - t2), ("total", t3 - t0)):
                times[k].append(v * 1000)
    res = {k: {"p50_ms": float(np.percentile(v, 50)), "p99_ms": float(np.percentile(v, 99))} for k, v in times.items()}
    res["hz_at_p50"] = 1000.0 / res["total"]["p50_ms"]
    return res


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--detector", default=None)
    parser.add_argument("--pilot", action="append", default=[], help="FEATURES=path.onnx (repeatable)")
    parser.add_argument("--n", type=int, default=300, help="loop iterations per measurement")
    parser.add_argument("--json", default="benchmarks/results/onboard.json")
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp())
    detector = args.detector
    if detector is None:
        import torch

        from gatevision.tinyyolo import TinyYolo, TinyYoloConfig
        from gatevision.tinyyolo.export import export_onnx

        torch.manual_seed(0)
        detector = str(export_onnx(TinyYolo(TinyYoloConfig(input_size=256, width=0.25)), folder / "det.onnx"))
    pilots = dict(p.split("=", 1) for p in args.pilot) or {f: _make_pilot(f, detector, folder)
                                                            for f in ("bbox", "basic-bb")}
    rng = np.random.default_rng(0)
    frames = {"4:3 640x480": rng.integers(0, 255, (480, 640, 3), dtype=np.uint8),
              "16:9 1280x720": rng.integers(0, 255, (720, 1280, 3), dtype=np.uint8)}
    res = {"threads": 1, "detector": detector}
    for features, path in pilots.items():
        for name, frame in frames.items():
            r = _measure(path, detector, frame, args.n)
            res[f"{features} {name}"] = r
            print(f"{features:9s} {name:14s} " + "  ".join(f"{k} p50 {v['p50_ms']:.2f} p99 {v['p99_ms']:.2f} ms"
                                                         for k, v in r.items() if isinstance(v, dict))
                  + f"  -> {r['hz_at_p50']:.0f} Hz")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
