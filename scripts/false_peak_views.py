"""The views behind session 22's hard-start timeouts: for four seeds, the turn's view nearest the gate's
bearing (left) and the view of the turn's peak (right), with the detector's box (green); the
same renders as scripts/turn_cue.py (24 headings per seed, in order). Writes docs/hard_s22/false_peaks.jpg.

    python scripts/false_peak_views.py"""
import numpy as np
from dataclasses import replace
from PIL import Image
from gatevision.nav.env import GateNavEnv, NavEnvConfig
from gatevision.tinyyolo.runtime import GateDetector
det = GateDetector("weights/detector.onnx")
env = GateNavEnv(NavEnvConfig(image_size=det.input_size, start="hard"))
rows = []
for seed, want in ((100004, (60, 150)), (100007, (90, 330)), (100047, (45, 330)), (100043, (315, 240))):
    env.reset(seed=seed); s = env.state
    imgs = []
    for h in np.arange(24) * 15.0:
        env.state = replace(s, yaw=float(s.yaw + np.radians(h)))
        imgs.append(env._render_camera())
    b = det(np.stack(imgs), outputs=("bbox",))["bbox"]
    tiles = []
    for h in want:
        k = int(h // 15); im = imgs[k].copy(); S = im.shape[0]; bb = b[k]
        x0, y0, x1, y1 = [int(np.clip(v * S, 0, S - 1)) for v in (bb[1]-bb[3]/2, bb[2]-bb[4]/2, bb[1]+bb[3]/2, bb[2]+bb[4]/2)]
        im[y0:y1, [x0, x1]] = (0, 255, 0); im[[y0, y1], x0:x1] = (0, 255, 0)
        print(seed, h, bb.round(2)); tiles.append(im)
    rows.append(np.concatenate(tiles, 1))
Image.fromarray(np.concatenate(rows, 0)).save("docs/hard_s22/false_peaks.jpg", quality=85)
