"""Session 55: detectors (TAG=PATH) on a main job's seed-1 splits and on a 1600-image seed-1 split whose negatives
are framed on the pool's other objects (calibration_s53's ``framed_seed1``): mean IoU / recall@0.5 / AP@0.5 /
negatives with a box at each detector's saved threshold (``evaluate_detector``), and the framed negatives boxed
against recall@0.5 at fixed thresholds (one pass of the detector per split), so that a threshold moved by the
selection split is told from a better network.

    python benchmarks/results/objneg8k_s55/score.py TAG=DET.onnx [...] --run M --framed F --json J --table T
"""

import argparse
import functools
import json
from pathlib import Path

import numpy as np

from gatevision.nav.robust import file_digest
from gatevision.tinyyolo import GateDetector
from gatevision.tinyyolo.evaluate import evaluate_detector

SPLITS = {"paper 3-9 m": "dataset_eval_paper", "mixed 3-9 m": "dataset_eval", "mixed 3-16 m": "dataset_eval_far",
          "paper 3-16 m": "dataset_eval_far_paper"}
THRESHOLDS = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8)


@functools.cache
def _tradeoff():
    """Session 51's ``tradeoff.py`` (its ``scores``: confidence, best IoU, positive, per test image)."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "width05_s51" / "tradeoff.py"
    spec = importlib.util.spec_from_file_location("tradeoff_s51", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def per_image(det: GateDetector, folder: Path) -> dict[str, np.ndarray]:
    """Confidence, best IoU with the label, positive or not and the manifest kind of every test image."""
    kinds = {}
    for line in (folder / "manifest.jsonl").read_text().splitlines():
        r = json.loads(line)
        if r["split"] == "test":
            kinds[f"{r['index']:06d}"] = r["kind"]
    conf, iou, positive = _tradeoff().scores(det, folder)
    stems = [p.stem for p in sorted((folder / "images/test").glob("*"))]  # scores' order
    return {"conf": conf, "iou": iou, "positive": positive, "kind": np.array([kinds[s] for s in stems])}


def recall_at(r: dict[str, np.ndarray], t: float) -> float:
    """recall@0.5 at threshold ``t`` of ``per_image``'s arrays."""
    return float(((r["conf"] >= t) & (r["iou"] >= 0.5) & r["positive"]).sum() / r["positive"].sum())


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
            row["fixed"].append({"threshold": t, "framed_boxed": float((fr["conf"][framed] >= t).mean()),
                                 "mixed 3-9 m recall": recall_at(near, t), "mixed 3-16 m recall": recall_at(far, t),
                                 "framed split recall": recall_at(fr, t)})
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
