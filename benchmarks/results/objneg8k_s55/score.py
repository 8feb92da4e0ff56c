"""Session 55: detectors (TAG=PATH) on a main job's seed-1 splits and on a 1600-image seed-1 split whose negatives
are framed on the pool's other objects (calibration_s53's ``framed_seed1``): mean IoU / recall@0.5 / AP@0.5 /
negatives with a box at each detector's saved threshold (``evaluate_detector``), and the framed negatives boxed
against recall@0.5 at fixed thresholds (one pass of the detector per split), so that a threshold moved by the
selection split is told from a better network.

    python benchmarks/results/objneg8k_s55/score.py TAG=DET.onnx [...] --run M --framed F --json J --table T
"""

import argparse
import json
from pathlib import Path

import numpy as np
from PIL import Image

from gatevision.tinyyolo import GateDetector
from gatevision.tinyyolo.evaluate import evaluate_detector
from gatevision.tinyyolo.metrics import best_ious

SPLITS = {"paper 3-9 m": "dataset_eval_paper", "mixed 3-9 m": "dataset_eval", "mixed 3-16 m": "dataset_eval_far",
          "paper 3-16 m": "dataset_eval_far_paper"}
THRESHOLDS = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8)


def per_image(det: GateDetector, folder: Path) -> dict[str, np.ndarray]:
    """Confidence, best IoU with the label, positive or not and the manifest kind of every test image."""
    kinds = {}
    for line in (folder / "manifest.jsonl").read_text().splitlines():
        r = json.loads(line)
        if r["split"] == "test":
            kinds[f"{r['index']:06d}"] = r["kind"]
    images = sorted((folder / "images/test").glob("*"))
    conf, ious, positive = [], [], []
    for i in range(0, len(images), 32):
        chunk = images[i:i + 32]
        boxes = det([np.asarray(Image.open(p).convert("RGB")) for p in chunk], outputs=("bbox",))["bbox"]
        truth = []
        for p in chunk:
            words = (folder / "labels/test" / f"{p.stem}.txt").read_text().split()
            truth.append(np.array([[float(x) for x in words[1:5]]]) if words else np.zeros((0, 4)))
        conf += list(boxes[:, 0])
        ious += list(best_ious(boxes, truth))
        positive += [len(t) > 0 for t in truth]
    return {"conf": np.array(conf), "iou": np.array(ious), "positive": np.array(positive),
            "kind": np.array([kinds[p.stem] for p in images])}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("detectors", nargs="+", help="TAG=PATH")
    p.add_argument("--run", type=Path, required=True)
    p.add_argument("--framed", type=Path, required=True)
    p.add_argument("--json", type=Path, required=True)
    p.add_argument("--table", type=Path, required=True)
    args = p.parse_args()
    out = json.loads(args.json.read_text()) if args.json.exists() else {}
    for item in args.detectors:
        tag, path = item.split("=", 1)
        det = GateDetector(path)
        from gatevision.nav.robust import file_digest

        digest = file_digest(path)
        if out.get(tag, {}).get("digest") == digest:
            continue  # scored already
        row = {"path": path, "digest": digest, "threshold": det.threshold, "saved": {}, "fixed": []}
        for name, folder in SPLITS.items():
            row["saved"][name] = evaluate_detector(det, args.run / folder, "test")
        row["saved"]["framed split (1600)"] = evaluate_detector(det, args.framed, "test")
        row["saved"]["framed negatives (400)"] = evaluate_detector(det, args.framed, "test", kinds=("negative_object",))
        near, far, fr = (per_image(det, f) for f in (args.run / "dataset_eval", args.run / "dataset_eval_far",
                                                       args.framed))
        framed = fr["kind"] == "negative_object"
        for t in THRESHOLDS:
            hit = lambda r: float(((r["conf"] >= t) & (r["iou"] >= 0.5) & r["positive"]).sum() / r["positive"].sum())  # noqa: E731
            row["fixed"].append({"threshold": t, "framed_boxed": float((fr["conf"][framed] >= t).mean()),
                                 "mixed 3-9 m recall": hit(near), "mixed 3-16 m recall": hit(far),
                                 "framed split recall": hit(fr)})
        out[tag] = row
        print(tag, f"threshold {row['threshold']:.3f}", flush=True)
    args.json.write_text(json.dumps(out, indent=1) + "\n")
    cols = [*SPLITS, "framed split (1600)"]
    lines = ["Cells: mean IoU / recall@0.5 / AP@0.5 / negatives with a box, at each detector's saved threshold.", "",
             "| detector (threshold) | " + " | ".join(cols) + " | framed negatives (400) boxed |",
             "|" + "---|" * (len(cols) + 2)]
    for tag, row in out.items():
        s = row["saved"]
        cells = [f"{s[c]['mean_iou']:.3f} / {s[c]['recall_50']:.3f} / {s[c]['ap_50']:.3f} / "
                 f"{100 * s[c]['fpr_negatives']:.1f}%" for c in cols]
        lines.append(f"| {tag} ({row['threshold']:.3f}) | " + " | ".join(cells)
                     + f" | {100 * s['framed negatives (400)']['fpr_negatives']:.1f}% |")
    lines += ["", "Fixed thresholds: framed negatives (400) boxed / mixed 3-9 m recall@0.5 / mixed 3-16 m recall@0.5.", "",
              "| threshold | " + " | ".join(out) + " |", "|" + "---|" * (len(out) + 1)]
    for i, t in enumerate(THRESHOLDS):
        lines.append(f"| {t:.1f} | " + " | ".join(
            f"{100 * r['fixed'][i]['framed_boxed']:.1f}% / {r['fixed'][i]['mixed 3-9 m recall']:.3f} / "
            f"{r['fixed'][i]['mixed 3-16 m recall']:.3f}" for r in out.values()) + " |")
    args.table.write_text("\n".join(lines) + "\n")
    print(args.table.read_text())


if __name__ == "__main__":
    main()
