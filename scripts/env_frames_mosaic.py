"""A mosaic of an env-frames folder's test split (scripts/env_frames.py) with two detectors' boxes:
the label white, the first detector's box red, the second's green (each drawn at or above its own
saved threshold). Every 12th positive (8 of them), then every 60th negative (4).

    python scripts/env_frames_mosaic.py --frames runs/s25/env_frames \\
        --detectors weights/detector.onnx runs/s25/detector/detector.onnx --out docs/env_frames_s25.jpg
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from gatevision.tinyyolo.runtime import GateDetector

COLOURS = ((0, 0, 255), (0, 255, 0))  # BGR: red, green


def _rect(img: np.ndarray, box, colour, grow: int = 0) -> None:
    h, w = img.shape[:2]
    cx, cy, bw, bh = (float(v) for v in box)
    cv2.rectangle(img, (int((cx - bw / 2) * w) - grow, int((cy - bh / 2) * h) - grow),
                  (int((cx + bw / 2) * w) + grow, int((cy + bh / 2) * h) + grow), colour, 1)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", required=True, help="a scripts/env_frames.py folder")
    p.add_argument("--detectors", nargs=2, required=True, metavar=("RED", "GREEN"), help="two .onnx files")
    p.add_argument("--out", required=True, help="image to write (.jpg or .png)")
    args = p.parse_args(argv)
    root = Path(args.frames)
    labels = sorted((root / "labels" / "test").glob("*.txt"))
    if not labels:
        raise SystemExit(f"env_frames_mosaic: {str(root)!r} has no labels/test/*.txt (a scripts/env_frames.py folder)")
    for d in args.detectors:
        if not Path(d).is_file():
            raise SystemExit(f"env_frames_mosaic: detector {d!r} does not exist")
    dets = [GateDetector(d) for d in args.detectors]
    pos = [f for f in labels if f.read_text().strip()][::12][:8]
    neg = [f for f in labels if not f.read_text().strip()][::60][:4]
    tiles = []
    for lab in pos + neg:
        img = cv2.imread(str(root / "images" / "test" / f"{lab.stem}.jpg"))
        rgb = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
        for det, colour in zip(dets, COLOURS):
            row = det([rgb], outputs=("bbox",))["bbox"][0]
            if float(row[0]) >= det.threshold:
                _rect(img, row[1:5], colour)
        fields = lab.read_text().split()
        if fields:
            _rect(img, fields[1:5], (255, 255, 255), grow=1)
        tiles.append(img)
    while len(tiles) % 6:
        tiles.append(np.zeros_like(tiles[0]))
    mosaic = np.vstack([np.hstack(tiles[i:i + 6]) for i in range(0, len(tiles), 6)])
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(args.out, mosaic, [cv2.IMWRITE_JPEG_QUALITY, 85])
    print(f"env_frames_mosaic: {len(pos)} positives, {len(neg)} negatives -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
