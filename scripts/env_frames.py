"""Detector training frames from the navigation env itself: what the vehicle sees on its starts.

Session 22 found the ``hard`` start's remaining timeouts to be starts where, on the first turn,
a false box (on empty far water or a pale pool prop) outscores a gate 11-15 m away
(``scripts/turn_cue.py``, ``scripts/false_peak_views.py``). The detector never trained on the
env's own renders at those poses (the generator draws its cameras 3-16 m from the gate, aimed at
it or turned away). This writes a YOLO-layout folder of env frames: for each seeded episode
(seeds from ``--seed``, distinct from the evaluation seeds 100000+ and the tuning seeds 200000+),
the start pose turned through ``--headings`` equal steps, plus ``--along`` poses between the start
and the gate (>= 2.5 m from it, in the water, clear of props) with a random heading. Each frame is the env's camera image at the detector's input
size (the env's renderer, water and noise of that episode), labelled from the gate's segmentation
mask as the generator does (``gatevision.datagen.scene.mask_box``; a positive needs >= ``--min-box-px``
visible pixels each side, a smaller sliver is dropped, not written as a negative). With
``--min-visibility R`` a positive is also rendered with the gate hidden, and one whose gate changes
the image by less than R times the clutter it sits in (the generator's ``--min-visibility``
measure) is dropped too: a gate lost in the far haze is not taught as a box.

    python scripts/env_frames.py --out runs/s24/env_frames --episodes 200 --seed 400000 \\
        --test-episodes 30 --test-seed 410000
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from gatevision.datagen.scene import gate_visibility, mask_box
from gatevision.nav.env import STARTS, GateNavEnv, NavEnvConfig
from gatevision.sim.camera import REFERENCE_WIDTH
from gatevision.sim.water import apply_water
from gatevision.tinyyolo.runtime import GateDetector


def frame_and_box(env: GateNavEnv, state, min_px: int, min_visibility: float = 0.0
                  ) -> tuple[np.ndarray, tuple | None, bool, float | None]:
    """The env's camera image at ``state``, the gate's visible box (x0, y0, x1, y1) or None, whether
    the frame is usable (False for a sliver below ``min_px``, or, with ``min_visibility`` > 0, a gate
    whose signal / clutter ratio is below it: neither a positive nor a negative), and that ratio
    (None when not measured). The ratio is the generator's
    (:func:`gatevision.datagen.scene.gate_visibility`): the same pose rendered with the gate hidden
    and finished with the same noise draws, so the pair differs only where the gate is."""
    camera = env._camera(state)
    frame = env.world.render(camera, env.camera, env.light)
    scale = env.camera.width / REFERENCE_WIDTH
    stream = env.np_random.bit_generator.state
    image = apply_water(frame.rgb, frame.range, env.water, env.np_random, scale=scale)
    box = mask_box(frame.segmentation == env.world.gate_id)
    if box is None:
        return image, None, True, None
    w, h = (box[2] - box[0]) * env.camera.width, (box[3] - box[1]) * env.camera.height
    if not (w >= min_px and h >= min_px):
        return image, box, False, None
    if min_visibility <= 0:
        return image, box, True, None
    env.world.set_gate(None)
    try:
        bare_frame = env.world.render(camera, env.camera, env.light)
    finally:
        env.world.set_gate(env.gate_pose)
    same = np.random.Generator(type(env.np_random.bit_generator)())
    same.bit_generator.state = stream
    bare = apply_water(bare_frame.rgb, bare_frame.range, env.water, same, scale=scale)
    ratio = gate_visibility(image, bare, frame.segmentation == env.world.gate_id)[2]
    return image, box, bool(ratio >= min_visibility), float(ratio)


def write_split(out: Path, split: str, args, seed: int, episodes: int, det_size: int) -> dict:
    (out / "images" / split).mkdir(parents=True, exist_ok=True)
    (out / "labels" / split).mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    counts = {"positive": 0, "negative": 0, "sliver_dropped": 0, "faint_dropped": 0}
    index = 0
    envs = {start: GateNavEnv(NavEnvConfig(image_size=det_size, start=start)) for start in set(args.starts)}
    for k in tqdm(range(episodes), desc=f"{split} episodes"):
        start = args.starts[k % len(args.starts)]
        env = envs[start]
        env.reset(seed=seed + k)
        s0 = env.state
        poses = [replace(s0, yaw=float(s0.yaw + np.radians(h))) for h in np.arange(args.headings) * 360.0 / args.headings]
        to_gate = env.gate_centre[:2] - s0.position[:2]
        bearing = float(np.arctan2(to_gate[1], to_gate[0]))
        for _ in range(args.along):
            for _try in range(50):  # a pose the vehicle could be in: in the water, clear of props, >= 2.5 m out
                u = rng.uniform(0.1, 0.85)
                pos = s0.position.copy()
                pos[:2] = s0.position[:2] + u * to_gate + rng.normal(0.0, 0.8, 2)
                yaw = float(bearing + np.radians(rng.uniform(-90.0, 90.0)))
                if (np.linalg.norm(env.gate_centre[:2] - pos[:2]) >= 2.5 and env._in_pool(pos)
                        and not env._contact(pos, yaw)):
                    poses.append(replace(s0, position=pos, yaw=yaw))
                    break
        for state in poses:
            image, box, usable, ratio = frame_and_box(env, state, args.min_box_px, args.min_visibility)
            if not usable:
                counts["faint_dropped" if ratio is not None else "sliver_dropped"] += 1
                continue
            name = f"{index:06d}"
            cv2.imwrite(str(out / "images" / split / f"{name}.jpg"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR),
                        [cv2.IMWRITE_JPEG_QUALITY, 95])
            label = "" if box is None else "0 {:.6f} {:.6f} {:.6f} {:.6f}\n".format(
                (box[0] + box[2]) / 2, (box[1] + box[3]) / 2, box[2] - box[0], box[3] - box[1])
            (out / "labels" / split / f"{name}.txt").write_text(label)
            counts["negative" if box is None else "positive"] += 1
            index += 1
    for env in envs.values():
        env.close()
    return counts


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--out", required=True, help="new dataset folder (YOLO layout)")
    p.add_argument("--detector", default="weights/detector.onnx", help="its input size sets the frame size")
    p.add_argument("--starts", nargs="+", default=["hard", "hard", "hard", "unity"],
                   help=f"start presets, cycled over the episodes (of {', '.join(STARTS)})")
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--seed", type=int, default=400_000, help="first training episode seed")
    p.add_argument("--test-episodes", type=int, default=30)
    p.add_argument("--test-seed", type=int, default=410_000)
    p.add_argument("--headings", type=int, default=24, help="views of the start turn")
    p.add_argument("--along", type=int, default=8, help="views between the start and the gate")
    p.add_argument("--min-box-px", type=int, default=4, help="visible gate pixels each side for a positive")
    p.add_argument("--min-visibility", type=float, default=0.0,
                   help="a positive whose gate's signal / clutter ratio (the generator's --min-visibility "
                        "measure) is below this is dropped, neither positive nor negative; 0: off")
    args = p.parse_args(argv)
    if args.episodes < 1 or args.test_episodes < 0 or args.headings < 1 or args.along < 0 or args.min_box_px < 1 \
            or not 0.0 <= args.min_visibility < float("inf"):
        raise SystemExit("env_frames: --episodes and --headings must be >= 1, --test-episodes and --along >= 0, "
                         "--min-box-px >= 1, --min-visibility a finite number >= 0")
    unknown = sorted(set(args.starts) - set(STARTS))
    if unknown:
        raise SystemExit(f"env_frames: unknown start preset(s) {unknown}; known: {', '.join(STARTS)}")
    out = Path(args.out)
    if out.exists() and any(out.iterdir()):
        raise SystemExit(f"env_frames: {str(out)!r} is not empty; pick a new --out")
    if not Path(args.detector).is_file():
        raise SystemExit(f"env_frames: detector {args.detector!r} does not exist (an .onnx file)")
    size = GateDetector(args.detector).input_size
    summary = {"source": "scripts/env_frames.py", "camera": "square", "args": vars(args), "image_size": size,
               "train": write_split(out, "train", args, args.seed, args.episodes, size)}
    if args.test_episodes:
        summary["test"] = write_split(out, "test", args, args.test_seed, args.test_episodes, size)
    (out / "data.yaml").write_text("path: .\ntrain: images/train\nval: images/test\nnames: ['gate']\n")
    (out / "dataset.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(json.dumps({k: v for k, v in summary.items() if k in ("train", "test")}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
