"""Box confidence of the mixed detector on static frames at 1.5-6.5 m in each murky water type, raw, with a
percentile stretch, and with CLAHE (session 46; table in static_frames.txt)."""
import numpy as np, cv2
from dataclasses import replace
from gatevision.nav.evalrun import suite_controllers
from gatevision.nav.env import GateNavEnv
from gatevision.sim.water import WaterConfig
from gatevision.features.batch import DetectorFeaturizer
from gatevision.features.registry import get_feature
det_path = "weights/detector_mixed.onnx"
make, cfg = list(suite_controllers(["bbox"], det_path, None).values())[0][:2]
feat = DetectorFeaturizer(get_feature("bbox"), det_path, cfg.env.image_size)
def stretch(img, lo=1, hi=99):
    f = img.astype(np.float32)
    out = np.empty_like(f)
    for c in range(3):
        a, b = np.percentile(f[..., c], [lo, hi])
        out[..., c] = (f[..., c] - a) / max(b - a, 1.0)
    # keep a natural-looking water colour: map to [0.15, 0.85]
    return np.clip(40 + out * 175, 0, 255).astype(np.uint8)
def clahe(img):
    lab = cv2.cvtColor(img, cv2.COLOR_RGB2LAB)
    lab[..., 0] = cv2.createCLAHE(clipLimit=3.0, tileGridSize=(4, 4)).apply(lab[..., 0])
    return cv2.cvtColor(lab, cv2.COLOR_LAB2RGB)
rows = []
ds = [1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0, 6.5]
for wt in ["williamson2022:III", "williamson2022:1C", "williamson2022:3C", "williamson2022:5C"]:
    env = GateNavEnv(replace(cfg.env, water=WaterConfig(types=(wt,))))
    res = {k: [] for k in ("raw", "stretch", "clahe")}
    tiles = []
    for seed in (300021, 1001, 1002):
      for d in ds:
        env.reset(seed=seed, options={"start": (0.0, 0.0, -d, 0.0)})
        img = env._render_camera()
        for k, f in (("raw", lambda x: x), ("stretch", stretch), ("clahe", clahe)):
            im = f(img)
            res[k].append(feat(im[None])["bbox"][0][0])
            if seed == 300021 and k == "stretch":
                tiles.append(cv2.resize(im, (140, 140)))
    env.close()
    rows.append(np.hstack(tiles))
    for k, v in res.items():
        v = np.array(v).reshape(3, len(ds))
        print(wt[15:], k.ljust(8), " ".join(f"{x:.2f}" for x in np.median(v, 0)), flush=True)
import os; os.makedirs("/tmp/s46", exist_ok=True); cv2.imwrite("/tmp/s46/vis2.png", cv2.cvtColor(np.vstack(rows), cv2.COLOR_RGB2BGR))
