"""The views behind session 22's hard-start timeouts: for four seeds, the turn's view nearest the
gate's bearing (left) and the view of the turn's peak (right), with the detector's box (green);
the same renders as ``scripts/turn_cue.py`` (24 headings per seed, in order, shipped detector).

    python scripts/false_peak_views.py          (writes docs/hard_s22/false_peaks.jpg)
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from PIL import Image

from gatevision.nav.env import GateNavEnv, NavEnvConfig
from gatevision.tinyyolo.runtime import GateDetector

VIEWS = ((100004, (60, 150)), (100007, (90, 330)), (100047, (45, 330)), (100043, (315, 240)))
"""(seed, (heading nearest the gate's bearing, the peak's heading)), degrees from the start heading."""


def draw_box(image: np.ndarray, box: np.ndarray) -> np.ndarray:
    """``image`` with the detector's [C, x, y, w, h] box outlined in green."""
    out, size = image.copy(), image.shape[0]
    x0, y0, x1, y1 = (int(np.clip(v * size, 0, size - 1)) for v in (
        box[1] - box[3] / 2, box[2] - box[4] / 2, box[1] + box[3] / 2, box[2] + box[4] / 2))
    out[y0:y1, [x0, x1]] = (0, 255, 0)
    out[[y0, y1], x0:x1] = (0, 255, 0)
    return out


def main() -> None:
    det = GateDetector("weights/detector.onnx")
    env = GateNavEnv(NavEnvConfig(image_size=det.input_size, start="hard"))
    rows = []
    for seed, wanted in VIEWS:
        env.reset(seed=seed)
        start = env.state
        images = []
        for heading in np.arange(24) * 15.0:
            env.state = replace(start, yaw=float(start.yaw + np.radians(heading)))
            images.append(env._render_camera())
        boxes = det(np.stack(images), outputs=("bbox",))["bbox"]
        tiles = []
        for heading in wanted:
            k = int(heading // 15)
            print(f"seed {seed}, heading {heading} deg: box {boxes[k].round(2)}")
            tiles.append(draw_box(images[k], boxes[k]))
        rows.append(np.concatenate(tiles, 1))
    env.close()
    Image.fromarray(np.concatenate(rows, 0)).save("docs/hard_s22/false_peaks.jpg", quality=85)


if __name__ == "__main__":
    main()
