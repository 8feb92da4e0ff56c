"""Session 44: the framed negatives (runs/objneg_s43/eval_obj_framed, from objneg_s43/commands.sh) that either
detector boxes, with session 42's main-job detector's box in red and session 44's in green (each drawn only at or
above its own stored threshold, the confidence written beside it). Counts both detectors' boxed share, so it
re-checks detector_table.md's first column.

    python benchmarks/results/main_job_s44/framed_figure.py [--old runs/main_s42/detector/detector.onnx]
        [--new runs/main_s44/detector/detector.onnx] [--data runs/objneg_s43/eval_obj_framed]
        [--png docs/framed_negatives_s44.png]
"""

import argparse
import json
from pathlib import Path

import cv2
import numpy as np

from gatevision.tinyyolo.runtime import GateDetector

p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
p.add_argument("--old", default="runs/main_s42/detector/detector.onnx")
p.add_argument("--new", default="runs/main_s44/detector/detector.onnx")
p.add_argument("--data", default="runs/objneg_s43/eval_obj_framed")
p.add_argument("--png", default="docs/framed_negatives_s44.png")
p.add_argument("--tiles", type=int, default=16)
args = p.parse_args()

files = sorted((Path(args.data) / "images" / "test").iterdir())
if not files:
    raise SystemExit(f"{args.data}: no images under images/test")
images = [cv2.cvtColor(cv2.imread(str(f)), cv2.COLOR_BGR2RGB) for f in files]
dets = {"old": GateDetector(args.old), "new": GateDetector(args.new)}
boxes = {k: np.concatenate([d(images[i:i + 32], ("bbox",))["bbox"] for i in range(0, len(images), 32)])
         for k, d in dets.items()}
fired = {k: boxes[k][:, 0] >= dets[k].threshold for k in dets}
counts = {k: {"boxed": int(fired[k].sum()), "images": len(files), "threshold": float(dets[k].threshold)} for k in dets}
print(json.dumps(counts))
order = sorted(np.flatnonzero(fired["old"] | fired["new"]), key=lambda i: -max(boxes["old"][i, 0], boxes["new"][i, 0]))
tiles, size = [], 208
for i in order[:args.tiles]:
    img = cv2.resize(images[i], (size, size), interpolation=cv2.INTER_AREA).copy()
    for k, colour, row in (("old", (230, 40, 40), 14), ("new", (40, 220, 40), 30)):
        c, x, y, w, h = boxes[k][i]
        if fired[k][i]:
            x0, y0, x1, y1 = (int(round(v * size)) for v in (x - w / 2, y - h / 2, x + w / 2, y + h / 2))
            cv2.rectangle(img, (x0, y0), (x1, y1), colour, 2)
        cv2.putText(img, f"{'s42' if k == 'old' else 's44'} {c:.2f}", (4, row), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                    colour, 1, cv2.LINE_AA)
    tiles.append(img)
while len(tiles) % 4:
    tiles.append(np.zeros((size, size, 3), np.uint8))
grid = np.vstack([np.hstack(tiles[r:r + 4]) for r in range(0, len(tiles), 4)])
Path(args.png).parent.mkdir(parents=True, exist_ok=True)
cv2.imwrite(args.png, cv2.cvtColor(grid, cv2.COLOR_RGB2BGR))
(Path(__file__).parent / "framed_figure.json").write_text(json.dumps(counts, indent=1) + "\n")
print(f"{len(order)} images boxed by either -> {args.png}")
