"""Detector-training augmentation cost: CPU ms per image for each strength and each transform
of the strong set (same run, same images), and albumentations' ``RandomFog`` that the strong
set used until session 28.

    python benchmarks/augment_speed.py --json benchmarks/results/augment_speed.json

CPU time (``time.process_time``) of one process, so a busy machine changes it little; the
images are the ``cpu`` preset's 256x256 renders' size (random pixels: the transforms' cost does
not depend on the content). The ``cpu`` preset draws a batch of 30 augmented images per step.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np


def _ms_per_image(fn, images: list[np.ndarray]) -> float:
    fn(images[0])  # first call: lazy set-up
    start = time.process_time()
    for im in images:
        fn(im)
    return round((time.process_time() - start) / len(images) * 1e3, 3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=60, help="images per measurement")
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--fog-n", type=int, default=5, help="images for RandomFog (seconds each)")
    parser.add_argument("--json", default="benchmarks/results/augment_speed.json")
    args = parser.parse_args()
    import albumentations as A

    from gatevision.tinyyolo.data import _water_haze, augment, build_augmentation

    rng = np.random.default_rng(0)
    images = [rng.integers(0, 255, (args.size, args.size, 3), dtype=np.uint8) for _ in range(args.n)]
    box = np.array([[0.5, 0.5, 0.3, 0.2]], np.float32)
    results = {"n": args.n, "size": args.size, "cpus": os.cpu_count(), "albumentations": A.__version__,
               "machine": platform.processor() or platform.machine(), "strength_ms": {}, "transform_ms_at_p1": {}}
    for strength in ("paper", "strong"):
        t = build_augmentation(args.size, seed=0, strength=strength)
        results["strength_ms"][strength] = _ms_per_image(lambda im, t=t: augment(t, im, box), images)
    size = args.size
    each = {"WaterHaze": _water_haze()(strength=(0.1, 0.35), p=1),
            "RandomSunFlare": A.RandomSunFlare(flare_roi=(0.0, 0.0, 1.0, 0.4), src_radius=max(8, size // 4), p=1),
            "ISONoise": A.ISONoise(color_shift=(0.01, 0.05), intensity=(0.1, 0.5), p=1),
            "MotionBlur": A.MotionBlur(blur_limit=(3, 7), p=1),
            "ColorJitter": A.ColorJitter(brightness=(0.7, 1.3), contrast=(0.7, 1.3), saturation=(0.6, 1.4),
                                         hue=(-0.06, 0.06), p=1),
            "CLAHE": A.CLAHE(clip_limit=(1.0, 3.0), p=1),
            "RandomFog (until session 28)": A.RandomFog(fog_coef_range=(0.1, 0.35), alpha_coef=0.08, p=1)}
    for name, tr in each.items():
        c = A.Compose([tr], seed=0)
        subset = images[: args.fog_n] if name.startswith("RandomFog") else images
        results["transform_ms_at_p1"][name] = _ms_per_image(lambda im, c=c: c(image=im), subset)
    ms = results["strength_ms"]
    results["strong_over_paper"] = round(ms["strong"] / ms["paper"], 2)
    fog = results["transform_ms_at_p1"]
    results["randomfog_over_waterhaze"] = round(fog["RandomFog (until session 28)"] / fog["WaterHaze"], 1)
    print(json.dumps(results, indent=2))
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
