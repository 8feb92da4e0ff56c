"""Derive the detector-error model (``BoxNoise``) that ``oracle-bb`` training applies to the
privileged box, from a real detector on a labelled YOLO split.

    python scripts/measure_box_noise.py --detector weights/detector.onnx --data runs/main/dataset_eval \
        [--split test] [--json benchmarks/results/box_noise.json]

Prints the fitted model next to ``BoxNoise.measured()`` (the rounded values the main job's
teacher trains with) and writes both to JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gatevision.features.adapter import BoxNoise  # noqa: E402
from gatevision.tinyyolo.data import YoloDataset  # noqa: E402
from gatevision.tinyyolo.runtime import GateDetector  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--detector", required=True, help="detector .onnx or .pt")
    p.add_argument("--data", required=True, help="a YOLO-layout dataset folder")
    p.add_argument("--split", default="test", help="split to read (default: test)")
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--json", default=None, help="write the result here")
    args = p.parse_args(argv)
    detector = GateDetector(args.detector)
    data = YoloDataset.load(args.data, args.split)
    preds = []
    for start in range(0, len(data), args.batch):
        images = [data.read(i, detector.input_size) for i in range(start, min(start + args.batch, len(data)))]
        preds.append(detector(images, outputs=("bbox",))["bbox"])
    model, counts = BoxNoise.fit(np.concatenate(preds), data.boxes, detector.threshold)
    result = {"detector": args.detector, "data": args.data, "split": args.split, "fitted": asdict(model),
              "measured_preset": asdict(BoxNoise.measured()), **counts}
    print(json.dumps(result, indent=2))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
