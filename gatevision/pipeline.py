"""``gatevision-pipeline``: the main job, every stage at a CPU-sized preset, one report.

Stages so far: generate the dataset (Algorithm 1) and its preview. Later stages (detector,
controller) append to the same run folder and report. Each stage is resumable: rerunning
the command skips work already on disk.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from gatevision.datagen import DatagenConfig, generate, write_preview


@dataclass(frozen=True)
class PipelineConfig:
    """The CPU preset of the whole pipeline (see README, "The main job")."""

    train_n: int = 4000
    """Training images (the paper's 4000; ~1 min with 2 workers on a 2-core machine)."""
    test_n: int = 400
    """Test images of the training dataset (the paper's 400)."""
    seed: int = 0
    """Seed of the training dataset."""
    workers: int = max(1, min(2, os.cpu_count() or 1))
    """Processes for data generation."""


def run(cfg: PipelineConfig, out: Path, progress: bool = True) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    (out / "pipeline_config.json").write_text(json.dumps(asdict(cfg), indent=2) + "\n")
    timings: dict[str, float] = {}
    start = time.perf_counter()
    data_cfg = DatagenConfig(n=cfg.train_n, test_n=cfg.test_n, seed=cfg.seed)
    summary = generate(data_cfg, out / "dataset", workers=cfg.workers, progress=progress)
    preview = write_preview(out / "dataset", out / "dataset_preview.png")
    timings["datagen"] = time.perf_counter() - start
    lines = [
        "# gatevision pipeline report",
        "",
        "## 1. Synthetic dataset (Algorithm 1)",
        "",
        f"- {summary['counts']['train']} training and {summary['counts']['test']} test images in "
        f"`{out / 'dataset'}` (YOLO layout, `data.yaml`), seed {cfg.seed}.",
        f"- generated this run: {summary['generated']} images at {summary['images_per_s']} images/s "
        f"({cfg.workers} workers); stage time {timings['datagen']:.1f} s.",
        "",
        f"![dataset preview]({preview.name})",
        "",
    ]
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    return report


def main(argv: list[str] | None = None) -> int:
    d = PipelineConfig()
    p = argparse.ArgumentParser(prog="gatevision-pipeline", description=__doc__,
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--out", default="runs/main", help="run folder (resumable)")
    p.add_argument("--train-n", type=int, default=d.train_n, help="training images")
    p.add_argument("--test-n", type=int, default=d.test_n, help="test images")
    p.add_argument("--seed", type=int, default=d.seed, help="dataset seed")
    p.add_argument("--workers", type=int, default=d.workers, help="data generation processes")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    args = p.parse_args(argv)
    try:
        cfg = PipelineConfig(train_n=args.train_n, test_n=args.test_n, seed=args.seed, workers=args.workers)
        report = run(cfg, Path(args.out), progress=not args.no_progress)
    except (ValueError, FileNotFoundError, RuntimeError) as exc:
        print(f"gatevision-pipeline: error: {exc}", file=sys.stderr)
        return 2
    print(f"report: {report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
