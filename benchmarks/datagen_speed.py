"""Dataset generation speed: images/s at 416x416 with 1 and 2 workers (same run, same machine).

    python benchmarks/datagen_speed.py --n 400 --json benchmarks/results/datagen.json
    python benchmarks/datagen_speed.py --look transfer --n 200 --json benchmarks/results/datagen_transfer.json

Issue target on a 2-core machine: >= 40 images/s with 2 workers (the 4400-image default
run in under 2 minutes). Times include process start-up, as a user's run does.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

from gatevision.datagen import DatagenConfig, generate
from gatevision.datagen.config import LOOKS, with_look


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=400, help="images per measurement (train split only)")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--look", choices=LOOKS, default="paper", help="the generator's look (datagen --look)")
    parser.add_argument("--json", default="benchmarks/results/datagen.json")
    args = parser.parse_args()
    cfg = with_look(DatagenConfig(n=args.n, test_n=0), args.look)
    results = {"n": args.n, "look": args.look, "image_size": cfg.camera.width, "cpus": os.cpu_count(),
               "machine": platform.processor() or platform.machine(), "runs": []}
    for workers in args.workers:
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            summary = generate(cfg, Path(tmp) / "ds", workers=workers, progress=False)
            wall = time.perf_counter() - start
        run = {"workers": workers, "images_per_s": round(args.n / wall, 2), "wall_s": round(wall, 2),
               "loop_images_per_s": summary["images_per_s"]}
        results["runs"].append(run)
        print(f"workers={workers}: {run['images_per_s']:.1f} images/s ({wall:.1f} s for {args.n})")
    if len(results["runs"]) >= 2:
        base = results["runs"][0]["images_per_s"]
        for run in results["runs"][1:]:
            run["speedup_vs_first"] = round(run["images_per_s"] / base, 2)
    default_total = DatagenConfig().n + DatagenConfig().test_n
    best = max(r["images_per_s"] for r in results["runs"])
    results["default_run_estimate_s"] = round(default_total / best, 1)
    print(f"default run ({default_total} images) at the best rate: {results['default_run_estimate_s']} s")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
