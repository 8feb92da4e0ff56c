#!/usr/bin/env bash
# Session 43 (issue 9): the main job's detector (session 42's, md5 2c40c247 = weights/detector_mixed.onnx) with its
# threshold re-chosen by `gatevision-train-yolo threshold` on its own selection split (dataset_combined's test split:
# dataset_far's, 400 images of the mixed look at 3-16 m, seed 2) under false-positive caps, then scored on the held-out
# splits: the paper
# look and the mixed look at seed 1 (3-9 m), the mixed look 3-16 m, and the sim-to-real ablation's randomized split
# (everything on, 200 images; `python scripts/sim2real_ablation.py --reference` in polish_s42/commands.sh makes it).
set -euo pipefail
M=${M:-runs/main_s42}
ABL=${ABL:-/tmp/s42/abl/test_all_on}
OUT=${OUT:-runs/threshold_s43}
R=benchmarks/results/threshold_s43
Y=.venv/bin/gatevision-train-yolo
mkdir -p "$OUT"
for CAP in none 0.05 0.03 0.02 0.01; do
  DET=$OUT/detector_cap_$CAP.onnx
  F=""; [ $CAP != none ] && F="--max-fpr $CAP"
  [ -f "$DET" ] || $Y threshold --weights "$M/detector/detector.onnx" --data "$M/dataset_combined" $F --out "$DET" \
    --json "$R/choose_cap_$CAP.json" --plot "$R/choose_cap_$CAP.png" > /dev/null
  for S in dataset_eval_paper dataset_eval dataset_eval_far; do
    $Y eval --weights "$DET" --data "$M/$S" --json "$R/cap_${CAP}__$S.json" > /dev/null
  done
  $Y eval --weights "$DET" --data "$ABL" --json "$R/cap_${CAP}__randomized.json" > /dev/null
done
# the saved threshold (chosen during training on the same split) for comparison
for S in dataset_eval_paper dataset_eval dataset_eval_far; do
  $Y eval --weights "$M/detector/detector.onnx" --data "$M/$S" --json "$R/saved__$S.json" > /dev/null
done
$Y eval --weights "$M/detector/detector.onnx" --data "$ABL" --json "$R/saved__randomized.json" > /dev/null
python3 - "$R" <<'PY'
import json, sys, pathlib
r = pathlib.Path(sys.argv[1]); rows = []
for tag in ["saved", "cap_none", "cap_0.05", "cap_0.03", "cap_0.02", "cap_0.01"]:
    cells = []
    for s in ["dataset_eval_paper", "dataset_eval", "dataset_eval_far", "randomized"]:
        m = json.loads((r / f"{tag}__{s}.json").read_text())
        cells.append(f"{m['recall_50']:.3f} / {m['precision_50']:.3f} / {100 * m['fpr_negatives']:.1f}%")
    rows.append(f"| {tag} ({m['threshold']:.3f}) | " + " | ".join(cells) + " |")
head = ("| threshold rule (value) | paper seed 1, 3-9 m | mixed seed 1, 3-9 m | mixed 3-16 m | randomized |\n"
        "|---|---|---|---|---|")
(r / "table.md").write_text("recall@0.5 / precision@0.5 / negatives with a box\n\n" + head + "\n" + "\n".join(rows) + "\n")
print((r / "table.md").read_text())
PY
