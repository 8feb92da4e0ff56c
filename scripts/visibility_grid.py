"""Positives ranked by how visible their gate is (a labelling rule): renders a small dataset
with every positive's measure in its manifest and writes a grid, faintest first, each tile
marked kept or dropped at the threshold. Used to choose the thresholds by eye (docs/RESULTS.md):

    python scripts/visibility_grid.py --out docs/visibility_labels.png --threshold 0.007
    python scripts/visibility_grid.py --look transfer --measure visibility --threshold 1.2 \
        --image-size 256 --images 240 --out docs/visibility_transfer.png

``--measure contrast`` is ``DatagenConfig.min_contrast`` (full Jerlov range, paper look by
default); ``--measure visibility`` is ``min_visibility`` (the with/without-gate ratio of
signal over clutter), for the randomized looks.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import cv2
import numpy as np

from dataclasses import replace

from gatevision.datagen import DatagenConfig, generate
from gatevision.datagen.config import LOOKS, with_look
from gatevision.sim.water import JERLOV_FULL, WaterConfig


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="docs/visibility_labels.png", help="grid PNG to write")
    p.add_argument("--threshold", type=float, default=None,
                   help="the rule's threshold to mark (default: 0.007 for contrast, 1.2 for visibility)")
    p.add_argument("--images", type=int, default=160, help="images to render (half are positives)")
    p.add_argument("--tiles", type=int, default=24, help="tiles in the grid (the faintest positives first)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--look", default=None, choices=LOOKS, help="a named look (default: paper + full Jerlov range)")
    p.add_argument("--measure", default="contrast", choices=("contrast", "visibility"))
    p.add_argument("--image-size", type=int, default=416, help="output size (the ablation renders 256)")
    p.add_argument("--json", default=None, help="also write every positive's measures here")
    p.add_argument("--water-range", choices=("paper", "full"), default=None,
                   help="override the look's water types (full: every Jerlov type)")
    args = p.parse_args(argv)
    if args.threshold is None:
        args.threshold = 0.007 if args.measure == "contrast" else 1.2
    with tempfile.TemporaryDirectory() as tmp:
        cfg = DatagenConfig(n=args.images, test_n=0, seed=args.seed, water=WaterConfig(types=JERLOV_FULL))
        cfg = replace(cfg, camera=replace(cfg.camera, width=args.image_size, height=args.image_size))
        if args.look:
            cfg = with_look(cfg, args.look)
        if args.water_range:
            cfg = replace(cfg, water=replace(cfg.water, types=JERLOV_FULL if args.water_range == "full"
                                             else WaterConfig().types))
        # ~every positive kept, its measures recorded
        cfg = replace(cfg, min_contrast=1e-6, min_visibility=1e-6 if args.measure == "visibility" else 0.0,
                      invisible_gates="negative")
        generate(cfg, tmp, progress=False)
        rows = [json.loads(line) for line in (Path(tmp) / "manifest.jsonl").read_text().splitlines()]

        def measure(r):
            return r["contrast"] if args.measure == "contrast" else r["visibility"][2]

        key = "contrast" if args.measure == "contrast" else "visibility"
        # a mixed look's paper-look images are not measured
        pos = sorted((r for r in rows if r["kind"] == "positive" and r.get(key) is not None), key=measure)
        below = sum(measure(r) < args.threshold for r in pos)
        # the faintest tiles and the ones around the threshold
        pick = pos[: args.tiles // 2] + pos[max(0, below - args.tiles // 4): below + args.tiles // 4]
        pick = sorted({r["index"]: r for r in pick}.values(), key=measure)[: args.tiles]
        tiles = []
        for r in pick:
            im = cv2.resize(cv2.imread(str(Path(tmp) / "images" / "train" / f"{r['index']:06d}.jpg")), (208, 208))
            kept = measure(r) >= args.threshold
            colour = (0, 200, 0) if kept else (0, 0, 255)
            if r["box_xyxy"]:  # None where the gate measured 0 (no box written)
                x0, y0, x1, y1 = (np.array(r["box_xyxy"]) * 208).astype(int)
                cv2.rectangle(im, (x0, y0), (x1, y1), colour, 1)
            text = (f"{r['contrast']:.4f}" if args.measure == "contrast" else
                    "{:.3f}/{:.3f}={:.2f}".format(*r["visibility"]))
            cv2.putText(im, f"{text} {r['water']['water_type'].split(':')[1]}", (4, 16),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour, 1, cv2.LINE_AA)
            cv2.putText(im, "kept" if kept else "dropped", (4, 200), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1,
                        cv2.LINE_AA)
            tiles.append(im)
        while len(tiles) % 6:
            tiles.append(np.zeros_like(tiles[0]))
        grid = np.vstack([np.hstack(tiles[i:i + 6]) for i in range(0, len(tiles), 6)])
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(args.out, grid)
        summary = {"positives": len(pos), "below_threshold": below, "threshold": args.threshold,
                   "unchanged": sum(measure(r) == 0 for r in pos),
                   "measure": args.measure, "look": args.look,
                   "by_type": {t: [sum(measure(r) < args.threshold for r in pos if r["water"]["water_type"] == t),
                                   sum(r["water"]["water_type"] == t for r in pos)]
                               for t in sorted({r["water"]["water_type"] for r in pos})},
                   "out": args.out}
        if args.json:
            Path(args.json).write_text(json.dumps([{k: r.get(k) for k in ("index", "contrast", "visibility", "box",
                                                                            "mask_pixels", "water")} for r in pos]))
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
