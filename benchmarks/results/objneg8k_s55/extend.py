"""Session 55: the main job's framed-negative data at twice its size, as `gatevision-pipeline --detector-object-n
8000` would make it: the DatagenConfig of M/dataset_object with n 8000 (seed 5 still). An image depends only on
(config, split, index) and n does not enter it, so images 0-3999 are M's own: they are hard-linked in and only
4000-7999 are rendered (the generator resumes a folder of the same config). Then the far fine-tune's combined data
with them, as the pipeline's `combine_datasets` call.

    python benchmarks/results/objneg8k_s55/extend.py --run M --out X [--n 8000]
"""

import argparse
import json
import os
from dataclasses import replace
from pathlib import Path

from gatevision.datagen import DatagenConfig, generate, layout
from gatevision.pipeline import combine_datasets


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--run", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--n", type=int, default=8000)
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args()
    src = args.run / "dataset_object"
    saved = json.loads((src / "dataset.json").read_text())["config"]
    cfg = replace(DatagenConfig.from_dict(saved), n=args.n)
    dst = args.out / "dataset_object"
    layout.prepare(dst, cfg.to_dict(), overwrite=False)
    for sub in ("images/train", "labels/train", "meta/train"):
        (dst / sub).mkdir(parents=True, exist_ok=True)
        for f in (src / sub).iterdir():
            if not (dst / sub / f.name).exists():
                os.link(f, dst / sub / f.name)
    print(generate(cfg, dst, workers=args.workers, progress=False))
    combined = args.out / "dataset_combined"
    if not combined.exists():
        print(combine_datasets(combined, train=[("near", args.run / "dataset"), ("far", args.run / "dataset_far"),
                                                ("obj", dst)], test=[("far", args.run / "dataset_far")]))


if __name__ == "__main__":
    main()
