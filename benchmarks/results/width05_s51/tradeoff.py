"""Session 51: each detector's recall against its false boxes as the threshold moves (one pass of the
detector per split, then every threshold): framed negatives boxed (FRAMED: commands.sh's 400) against
recall@0.5 and the usual negatives' false boxes on M's seed-1 splits.

    python benchmarks/results/width05_s51/tradeoff.py DETECTOR.onnx [...] --run M --framed F_framed --json OUT
"""

import argparse
import json
from pathlib import Path

import numpy as np
from PIL import Image

from gatevision.tinyyolo import GateDetector
from gatevision.tinyyolo.metrics import best_ious

THRESHOLDS = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)


def scores(det: GateDetector, folder: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Confidence, IoU with the label and whether a gate is labelled, per test image."""
    images = sorted((folder / "images/test").glob("*"))
    conf, ious, positive = [], [], []
    for i in range(0, len(images), 32):
        chunk = images[i:i + 32]
        boxes = det([np.asarray(Image.open(p).convert("RGB")) for p in chunk], outputs=("bbox",))["bbox"]
        truth = []
        for p in chunk:
            words = (folder / "labels/test" / f"{p.stem}.txt").read_text().split()
            truth.append(np.array([[float(x) for x in words[1:5]]]) if words else np.zeros((0, 4)))
        conf += list(boxes[:, 0])
        ious += list(best_ious(boxes, truth))
        positive += [len(t) > 0 for t in truth]
    return np.array(conf), np.array(ious), np.array(positive)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("detectors", nargs="+")
    p.add_argument("--run", type=Path, default=Path("/tmp/fresh_s48/runs/main"))
    p.add_argument("--framed", type=Path, default=Path("/tmp/s51/eval_obj1600_framed"))
    p.add_argument("--json", type=Path, required=True)
    args = p.parse_args()
    splits = {"framed": args.framed, "mixed 3-9 m": args.run / "dataset_eval",
              "mixed 3-16 m": args.run / "dataset_eval_far", "paper 3-9 m": args.run / "dataset_eval_paper"}
    out = {}
    for path in args.detectors:
        det = GateDetector(path)
        res = {k: scores(det, v) for k, v in splits.items()}
        rows = []
        for t in THRESHOLDS:
            row = {"threshold": t, "framed_boxed": float((res["framed"][0] >= t).mean())}
            for k in ("mixed 3-9 m", "mixed 3-16 m", "paper 3-9 m"):
                c, iou, pos = res[k]
                row[k] = {"recall_50": float(((c >= t) & (iou >= 0.5) & pos).sum() / pos.sum()),
                          "negatives_boxed": float((c[~pos] >= t).mean())}
            rows.append(row)
            print(path, f"t={t:.1f} framed {row['framed_boxed']:.1%} | " + " | ".join(
                f"{k} recall {row[k]['recall_50']:.3f}, negatives {row[k]['negatives_boxed']:.1%}"
                for k in ("mixed 3-9 m", "mixed 3-16 m", "paper 3-9 m")))
        out[path] = rows
    args.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
