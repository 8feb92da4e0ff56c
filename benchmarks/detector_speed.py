"""Detector speed: training images/s, and inference latency at batch 1 and 12 for torch eager
vs ONNX Runtime, for the paper-sized and the CPU-preset networks (same run, same machine).

    python benchmarks/detector_speed.py --json benchmarks/results/detector.json
    python benchmarks/detector_speed.py --cpu-widths 0.5 --json benchmarks/results/detector_widths.json

``--cpu-widths`` adds the CPU-preset network at other channel multipliers (``cpu@0.5``: what
``scripts/sim2real_ablation.py --width 0.5`` trains), timed in the same run.

Issue target: ONNX Runtime at least 1.5x faster than torch eager at batch 1 on this CPU.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from gatevision.tinyyolo.export import export_onnx
from gatevision.tinyyolo.loss import LossWeights, build_targets, yolo_loss
from gatevision.tinyyolo.model import TinyYolo
from gatevision.tinyyolo.runtime import GateDetector
from gatevision.tinyyolo.train import PRESETS


def _time(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", default="benchmarks/results/detector.json")
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--cpu-widths", type=float, nargs="*", default=[], metavar="W",
                        help="also time the cpu preset's network at these channel multipliers (e.g. 0.5)")
    args = parser.parse_args()
    torch.set_num_threads(os.cpu_count() or 1)
    results = {"threads": torch.get_num_threads(), "networks": {}}
    from dataclasses import replace

    networks = {"paper": PRESETS["paper"].model, "cpu": PRESETS["cpu"].model}
    networks.update({f"cpu@{w:g}": replace(PRESETS["cpu"].model, width=w) for w in args.cpu_widths})
    for name, mcfg in networks.items():
        model = TinyYolo(mcfg).eval()
        size = mcfg.input_size
        entry = {"input_size": size, "width": mcfg.width, "params": sum(p.numel() for p in model.parameters())}
        # training throughput (batch 30 as in the paper, one Adam step)
        train_model = TinyYolo(mcfg)
        opt = torch.optim.Adam(train_model.parameters(), lr=1e-4)
        x = torch.rand(30, 3, size, size)
        obj, target = build_targets([[(0.5, 0.5, 0.3, 0.2)]] * 30, mcfg.grid)

        def train_step():
            loss = yolo_loss(train_model(x)["grid"], obj, target, LossWeights())["total"]
            opt.zero_grad()
            loss.backward()
            opt.step()

        entry["train_images_per_s"] = round(30 / _time(train_step, max(2, args.repeats // 3)), 1)
        with tempfile.TemporaryDirectory() as tmp:
            onnx_path = export_onnx(model, Path(tmp) / "m.onnx")
            onnx_det = GateDetector(onnx_path)
            for batch in (1, 12):
                xb = np.random.default_rng(0).random((batch, 3, size, size), dtype=np.float32)
                xt = torch.from_numpy(xb)
                with torch.no_grad():
                    t_torch = _time(lambda: model(xt), args.repeats)
                t_onnx = _time(lambda: onnx_det.run_preprocessed(xb), args.repeats)
                entry[f"batch{batch}"] = {"torch_ms": round(t_torch * 1000, 2), "onnx_ms": round(t_onnx * 1000, 2),
                                          "onnx_speedup": round(t_torch / t_onnx, 2)}
        results["networks"][name] = entry
        print(f"{name}: {entry}")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
