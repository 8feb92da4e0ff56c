# Shrinking with cv2.INTER_LINEAR (GateDetector) or INTER_AREA (training): the same detector on the same splits.
# python benchmarks/results/threshold_s43/interp.py DETECTOR OUT.json DATASET... (the 1024-px split: gatevision-datagen
# --config runs/main_s42/dataset_eval/dataset.json --image-size 1024 --n 1 --test-n 200 --out /tmp/s43/mixed1024)
import json, sys
import cv2, numpy as np
from gatevision.tinyyolo.data import YoloDataset, read_image
from gatevision.tinyyolo.metrics import detection_metrics
from gatevision.tinyyolo.runtime import GateDetector
det = GateDetector(sys.argv[1]); S = det.input_size
out = {}
for d in sys.argv[3:]:
    ds = YoloDataset.load(d, "test")
    imgs = [read_image(p) for p in ds.images]
    for name, interp in (("linear", cv2.INTER_LINEAR), ("area", cv2.INTER_AREA)):
        preds = []
        for s in range(0, len(imgs), 32):
            x = np.stack([cv2.resize(im, (S, S), interpolation=interp).transpose(2, 0, 1) for im in imgs[s:s+32]]).astype(np.float32) / 255
            preds.append(det.run_preprocessed(x, ("bbox",))["bbox"])
        m = detection_metrics(np.concatenate(preds), ds.boxes, threshold=det.threshold)
        r = {k: round(m[k], 4) for k in ("mean_iou", "recall_50", "precision_50", "fpr_negatives", "ap_50")}
        out[f"{d} {imgs[0].shape[1]}x{imgs[0].shape[0]} {name}"] = r
        print(d, imgs[0].shape, name, r, flush=True)
json.dump(out, open(sys.argv[2], "w"), indent=1)
