#!/usr/bin/env bash
# Session 43 (issue 9), after commands.sh: object negatives at a larger dose and from the far fine-tune on, i.e. the
# main job's detector recipe with them in its data. Training images: the main job's 8000 (3-9 m seed 0, 3-16 m seed 2)
# plus 4000 of its look with --object-negatives 1.0 (seeds 5 and 6; 1000 framed negatives, 17% of the negatives).
# The far fine-tune (1500 steps at 1e-3 from runs/main_s42/detector_base/best.pt) and the last fine-tune (500 at 1e-4)
# with the main job's configs, seed 0 and selection split; then scored like commands.sh. SEED=1: a second training
# seed of both fine-tunes (folders far_obj_s1/, far_polish_obj_s1/, tag farobj_s1).
set -euo pipefail
SEED=${SEED:-0}
SUF=""; [ "$SEED" != 0 ] && SUF=_s$SEED
M=${M:-runs/main_s42}
ABL=${ABL:-/tmp/s42/abl/test_all_on}
OUT=${OUT:-runs/objneg_s43}
R=benchmarks/results/objneg_s43
Y=.venv/bin/gatevision-train-yolo
[ "$(ls $OUT/dataset_obj2/images/train 2>/dev/null | wc -l)" = 2000 ] || .venv/bin/gatevision-datagen \
  --config "$M/dataset/dataset.json" --object-negatives 1.0 --seed 6 --n 2000 --test-n 0 --workers 2 \
  --out "$OUT/dataset_obj2" --no-progress
.venv/bin/python - "$M" "$OUT" <<'PY'
import sys
from pathlib import Path
from gatevision.pipeline import combine_datasets
M, OUT = Path(sys.argv[1]), Path(sys.argv[2])
if not (OUT / "dataset_far_obj").exists():
    print(combine_datasets(OUT / "dataset_far_obj", train=[("near", M / "dataset"), ("far", M / "dataset_far"),
                                                         ("obj", OUT / "dataset_obj"), ("obj2", OUT / "dataset_obj2")],
                           test=[("far", M / "dataset_far")]))
PY
F=$OUT/far_obj$SUF; P=$OUT/far_polish_obj$SUF
[ -f "$F/best.pt" ] && [ -f "$F/eval.csv" ] && [ "$(tail -1 $F/eval.csv | cut -d, -f1)" = 1500 ] || \
  $Y --config "$M/detector_far/train_config.json" --data "$OUT/dataset_far_obj" --eval-data "$M/dataset_combined" \
    --init-from "$M/detector_base/best.pt" --seed "$SEED" --out "$F" --no-progress $([ -f "$F/last.pt" ] && echo --resume)
[ -f "$P/best.pt" ] && [ "$(tail -1 $P/eval.csv | cut -d, -f1)" = 500 ] || \
  $Y --config "$M/detector/train_config.json" --data "$OUT/dataset_far_obj" --eval-data "$M/dataset_combined" \
    --init-from "$F/best.pt" --seed "$SEED" --out "$P" --no-progress $([ -f "$P/last.pt" ] && echo --resume)
[ -f "$P/detector.onnx" ] || .venv/bin/gatevision-export-onnx --weights "$P/best.pt" --out "$P/detector.onnx" > /dev/null
DET=$P/detector.onnx; TAG=farobj$SUF
$Y eval --weights "$DET" --data "$OUT/eval_obj_framed" --json "$R/${TAG}__framed.json" > /dev/null
$Y eval --weights "$DET" --data "$OUT/eval_obj" --json "$R/${TAG}__eval_obj.json" > /dev/null
for S in dataset_eval_paper dataset_eval dataset_eval_far; do
  $Y eval --weights "$DET" --data "$M/$S" --json "$R/${TAG}__$S.json" > /dev/null
done
$Y eval --weights "$DET" --data "$ABL" --json "$R/${TAG}__randomized.json" > /dev/null
for D in main:$M/detector/detector.onnx obj:$OUT/polish_obj/detector.onnx $TAG:$DET; do
  for T in 0.472 0.6; do
    $Y eval --weights "${D#*:}" --data "$OUT/eval_obj_framed" --threshold $T --json "$R/${D%%:*}__framed_at_$T.json" > /dev/null
  done
done
python3 - "$R" <<'PY'
import json, sys, pathlib
r = pathlib.Path(sys.argv[1]); rows = []
splits = ["framed", "eval_obj", "dataset_eval_paper", "dataset_eval", "dataset_eval_far", "randomized"]
for tag in [t for t in ["main", "obj", "farobj", "farobj_s1"] if (r / f"{t}__framed.json").exists()]:
    cells = []
    for s in splits:
        m = json.loads((r / f"{tag}__{s}.json").read_text())
        if s == "framed":
            at = [json.loads((r / f"{tag}__framed_at_{t}.json").read_text())["fpr_negatives"] for t in ("0.472", "0.6")]
            cells.append(f"{100 * m['fpr_negatives']:.0f}% ({100 * at[0]:.0f}% / {100 * at[1]:.0f}%)")
        else:
            cells.append(f"{m['mean_iou']:.3f} / {m['recall_50']:.3f} / {m['ap_50']:.3f} / {100 * m['fpr_negatives']:.1f}%")
    thr = json.loads((r / f"{tag}__dataset_eval.json").read_text())["threshold"]
    rows.append(f"| {tag} ({thr:.3f}) | " + " | ".join(cells) + " |")
head = ("| detector (threshold) | framed negatives with a box (at 0.472 / 0.6) | object split seed 1 (200 + 200) |"
        " paper seed 1, 3-9 m | mixed seed 1, 3-9 m | mixed 3-16 m | randomized |\n|---|---|---|---|---|---|---|")
(r / "table.md").write_text("mean IoU / recall@0.5 / AP@0.5 / negatives with a box, each at its own threshold\n\n"
                            + head + "\n" + "\n".join(rows) + "\n")
print((r / "table.md").read_text())
PY
