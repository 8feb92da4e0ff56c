"""Session 53: the main job's detector with its saved threshold re-chosen under false-positive caps
(``gatevision-pipeline --detector-max-fpr``, done here on a finished run folder with the pipeline's own
``calibration_data`` and ``calibrate_threshold``, so nothing retrains), each file then scored at its saved
threshold on the run's held-out seed-1 splits and on the framed negatives of a seed-1 split (as session 51's
400: ``object_negatives`` 1, 1600 images, its ``negative_object`` images alone).

    python benchmarks/results/calibration_s53/measure.py --run M --work W --out benchmarks/results/calibration_s53
"""

import argparse
import json
import shutil
from dataclasses import replace
from pathlib import Path

from gatevision.datagen import generate
from gatevision.pipeline import calibrate_threshold, calibration_data, load_config
from gatevision.tinyyolo.evaluate import evaluate_detector

CAPS = (None, 0.10, 0.05, 0.02)
SPLITS = {"paper 3-9 m": ("dataset_eval_paper", None), "mixed 3-9 m": ("dataset_eval", None),
          "mixed 3-16 m": ("dataset_eval_far", None), "paper 3-16 m": ("dataset_eval_far_paper", None),
          "framed negatives (seed 1)": ("framed_seed1", ("negative_object",))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--run", type=Path, required=True)
    p.add_argument("--work", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--framed-n", type=int, default=1600, help="images of the seed-1 framed split (1600: 400 framed)")
    args = p.parse_args()
    cfg = load_config(json.loads((args.run / "pipeline_config.json").read_text()))
    cal = args.work / "dataset_calibration"
    generate(calibration_data(cfg), cal, workers=cfg.workers, progress=False)
    held_out = json.loads((args.run / "dataset_eval" / "dataset.json").read_text())["config"]
    assert held_out["seed"] == cfg.eval_seed
    framed = replace(calibration_data(cfg), seed=cfg.eval_seed, test_n=args.framed_n)  # the held-out seed, 400 framed
    generate(framed, args.work / "framed_seed1", workers=cfg.workers, progress=False)
    rows = []
    for cap in CAPS:
        det = args.work / f"cap_{cap}" / "detector.onnx"
        det.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(args.run / "detector" / "detector.onnx", det)
        calibration = calibrate_threshold(det, cal, cap) if cap is not None else None
        row = {"max_fpr": cap, "threshold": evaluate_detector(det, cal, "test")["threshold"],
               "calibration": calibration, "splits": {}}
        for name, (folder, kinds) in SPLITS.items():
            root = args.work / folder if folder == "framed_seed1" else args.run / folder
            row["splits"][name] = evaluate_detector(det, root, "test", kinds=kinds)
        rows.append(row)
        print(cap, f"threshold {row['threshold']:.3f}", " | ".join(
            f"{k} recall {m['recall_50']:.3f} boxed {m['fpr_negatives']:.1%}" for k, m in row["splits"].items()),
            flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "measure.json").write_text(json.dumps(rows, indent=2) + "\n")
    head = "| saved threshold | " + " | ".join(SPLITS) + " | paper 3-9 m mean IoU / precision |"
    lines = [head, "|" + "---|" * (len(SPLITS) + 2)]
    for row in rows:
        c = row["calibration"]
        rule = ("training's pick (max F1 on its own test split)" if c is None else
                f"`--detector-max-fpr {row['max_fpr']:g}`: calibration split {c['at_new']['fpr_negatives']:.1%} boxed, "
                f"recall {c['at_new']['recall_50']:.3f}")
        cells = [f"{m['recall_50']:.3f} / {m['fpr_negatives']:.1%}" if m["positives"] else f"{m['fpr_negatives']:.1%}"
                 for m in row["splits"].values()]
        paper = row["splits"]["paper 3-9 m"]
        cells.append(f"{paper['mean_iou']:.3f} / {paper['precision_50']:.3f}")
        lines.append(f"| {row['threshold']:.3f} ({rule}) | " + " | ".join(cells) + " |")
    ap = ", ".join(f"{k} {m['ap_50']:.3f}" for k, m in rows[0]["splits"].items() if m["positives"])
    lines.append(f"\nAP@0.5, the same at every threshold: {ap}")
    (args.out / "table.md").write_text("recall@0.5 / negatives with a box, at each file's saved threshold\n\n"
                                       + "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
