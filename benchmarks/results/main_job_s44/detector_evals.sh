#!/usr/bin/env bash
# Session 44 (issue 9): the main job's new detector (runs/main_s44/detector/detector.onnx, from commands.sh here) on
# the splits of benchmarks/results/objneg_s43 (run its commands.sh first for runs/objneg_s43/eval_obj*): the framed
# negatives alone, the whole object split, the seed-1 held-out splits and the randomized split (ABL=, the sim-to-real
# ablation's all-on test split, as in threshold_s43), each at the detector's own saved threshold. The table puts it
# beside objneg_s43's rows (session 42's detector, `main`; the far + last fine-tunes with 4000 framed-negative images
# added, training seeds 0 and 1, `farobj`, `farobj_s1`).
set -euo pipefail
M=${M:-runs/main_s44}
ABL=${ABL:-/tmp/s42/abl/test_all_on}
O=${O:-runs/objneg_s43}
R=benchmarks/results/main_job_s44
Y=.venv/bin/gatevision-train-yolo
DET=$M/detector/detector.onnx
$Y eval --weights "$DET" --data "$O/eval_obj_framed" --json "$R/s44__framed.json" > /dev/null
$Y eval --weights "$DET" --data "$O/eval_obj" --json "$R/s44__eval_obj.json" > /dev/null
for S in dataset_eval_paper dataset_eval dataset_eval_far; do
  $Y eval --weights "$DET" --data "$M/$S" --json "$R/s44__$S.json" > /dev/null
done
$Y eval --weights "$DET" --data "$ABL" --json "$R/s44__randomized.json" > /dev/null
python3 - "$R" benchmarks/results/objneg_s43 <<'PY'
import json, sys, pathlib
r, old = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
splits = ["framed", "eval_obj", "dataset_eval_paper", "dataset_eval", "dataset_eval_far", "randomized"]
rows = []
for folder, tag, name in [(old, "main", "session 42's main job (= detector_mixed.onnx until session 44)"),
                          (old, "farobj", "objneg_s43 far + last fine-tunes with framed negatives, seed 0"),
                          (old, "farobj_s1", "the same, training seed 1"), (r, "s44", "session 44's main job")]:
    cells = []
    for s in splits:
        m = json.loads((folder / f"{tag}__{s}.json").read_text())
        cells.append(f"{100 * m['fpr_negatives']:.0f}%" if s == "framed" else
                     f"{m['mean_iou']:.3f} / {m['recall_50']:.3f} / {m['ap_50']:.3f} / {100 * m['fpr_negatives']:.1f}%")
    thr = json.loads((folder / f"{tag}__dataset_eval.json").read_text())["threshold"]
    rows.append(f"| {name} ({thr:.3f}) | " + " | ".join(cells) + " |")
head = ("| detector (threshold) | framed negatives (100) with a box | object split seed 1 (200 + 200) |"
        " paper seed 1, 3-9 m | mixed seed 1, 3-9 m | mixed 3-16 m | randomized (200) |\n|---|---|---|---|---|---|---|")
(r / "detector_table.md").write_text("mean IoU / recall@0.5 / AP@0.5 / negatives with a box, each at its own "
                                     "threshold\n\n" + head + "\n" + "\n".join(rows) + "\n")
print((r / "detector_table.md").read_text())
PY
