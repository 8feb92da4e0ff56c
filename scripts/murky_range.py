"""How far the detector sees the gate in each of the suite's ``murky`` water types: the env's
camera placed on the gate's axis at the opening's height, facing it, at several distances, the
same scene seeds for every water type; per (water, distance) the median and lowest box
confidence over the seeds, and a picture (rows: water types; columns: distances). Used for the
docs/RESULTS.md's reading of the ``murky`` cell (session 18).

    python scripts/murky_range.py --detector runs/far13/detector/detector.onnx \
        --json benchmarks/results/murky_s18/range.json --png docs/murky_s18/range.png
    python scripts/murky_range.py --camera paper --detector runs/pcam19/detector/detector.onnx ...
        (the paper's squeezed 16:9 camera: a detector trained on it; session 19)
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from gatevision.nav.robust import MURKY_TYPES


def confidence_by_range(detectors: list[str], distances: list[float], seeds: list[int],
                        types: tuple[str, ...] = MURKY_TYPES, image_size: int | None = None, camera: str = "square"):
    """{detector: {water: {distance: [confidence per seed]}}} and the first seed's frames
    {(water, distance): image}."""
    from gatevision.nav.env import GateNavEnv, NavEnvConfig
    from gatevision.sim.water import WaterConfig
    from gatevision.tinyyolo.runtime import GateDetector

    dets = {d: GateDetector(d) for d in detectors}
    wrong = {d: det.camera for d, det in dets.items() if det.camera != camera}
    if wrong:
        raise ValueError(f"detector(s) trained on another camera than {camera!r}: {wrong}")
    size = image_size or max(det.input_size for det in dets.values())
    out = {d: {t: {} for t in types} for d in detectors}
    frames = {}
    for t in types:
        env = GateNavEnv(NavEnvConfig(image_size=size, camera=camera, water=WaterConfig(types=(t,))))
        try:
            for dist in distances:
                ims = np.stack([env.reset(seed=s, options={"start": (0.0, 0.0, -dist, 0.0)})[0]["image"] for s in seeds])
                frames[(t, dist)] = ims[0]
                for d, det in dets.items():
                    out[d][t][dist] = det(ims, outputs=("bbox",))["bbox"][:, 0].astype(float).round(3).tolist()
        finally:
            env.close()
    return out, frames


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--detector", nargs="+", required=True, help="detector .onnx file(s)")
    p.add_argument("--distances", nargs="+", type=float, default=[1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0, 6.0],
                   help="distances from the opening's plane, m")
    p.add_argument("--seeds", nargs="+", type=int, default=list(range(1000, 1010)), help="scene seeds")
    from gatevision.sim.camera import CAMERAS

    p.add_argument("--camera", choices=tuple(CAMERAS), default="square",
                   help="the env's camera (the detectors must have been trained on it)")
    p.add_argument("--types", nargs="+", default=list(MURKY_TYPES), help="water types (default: the suite's murky ones)")
    p.add_argument("--json", default=None, help="write the confidences here")
    p.add_argument("--png", default=None, help="write the picture here (the first seed's frames)")
    args = p.parse_args(argv)
    if any(d <= 0 for d in args.distances):
        raise SystemExit(f"--distances must be > 0 m, got {args.distances}")
    conf, frames = confidence_by_range(args.detector, args.distances, args.seeds, tuple(args.types),
                                       camera=args.camera)
    for d, by_water in conf.items():
        print(f"{d}: median box confidence [lowest] over {len(args.seeds)} scenes, by distance (m)")
        print("  water        " + " ".join(f"{x:>11g}" for x in args.distances))
        for t, row in by_water.items():
            print(f"  {t.split(':')[-1]:12s} " + " ".join(
                f"{np.median(row[x]):.2f} [{min(row[x]):.2f}]" for x in args.distances))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"seeds": args.seeds, "distances": args.distances, "camera": args.camera,
                                               "confidence": conf}, indent=1) + "\n")
    if args.png:
        import cv2

        types = list(next(iter(conf.values())))
        rows = []
        for t in types:
            tiles = []
            for x in args.distances:
                im = np.ascontiguousarray(frames[(t, x)][..., ::-1])
                cv2.putText(im, f"{t.split(':')[-1]} {x:g} m", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1)
                tiles.append(im)
            rows.append(np.concatenate(tiles, 1))
        Path(args.png).parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(args.png, np.concatenate(rows, 0))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
