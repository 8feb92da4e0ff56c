#!/usr/bin/env bash
# Session 50: does the main job's detector miss the `hard` start's far gates for want of far images in the look the
# env renders? The main job's far fine-tune reads 4000 far (3-16 m) images of the mixed look, half of them in the
# paper's look; the shipped detector.onnx (servo `hard` 0.98) had 4000 paper-look far images. Staged on session 48's
# fresh-clone run (M, seed 0, detector 004694ba: servo `hard` 0.90): the far and the last fine-tunes again from its
# detector_base, their training images the main job's own (near + far + framed negatives) plus 4000 paper-look
# images at 3-16 m (seed 7, not one the pipeline uses), the same configs, the same selection split. Then both
# detectors on the held-out splits (and a paper-look 3-16 m one), the sim-to-real ablation's randomized split and the
# framed negatives, and the servo on the pipeline's 50 `hard` episodes.
set -euo pipefail
M=${M:-/tmp/fresh_s48/runs/main}
X=${X:-/tmp/s50/farpaper}
R=benchmarks/results/far_paper_s50
G=.venv/bin/gatevision-datagen
Y=.venv/bin/gatevision-train-yolo
mkdir -p "$X"
[ -f "$X/dataset_far_paper/dataset.json" ] || $G --config "$M/dataset_far/dataset.json" --look paper --seed 7 --n 4000 \
  --test-n 0 --workers 2 --out "$X/dataset_far_paper" --no-progress
[ -f "$X/eval_far_paper/dataset.json" ] || $G --config "$M/dataset_eval_far/dataset.json" --look paper --workers 2 \
  --out "$X/eval_far_paper" --no-progress
[ -f "$X/abl/test_all_on/dataset.json" ] || .venv/bin/python scripts/sim2real_ablation.py --out "$X/abl" --seed 0 \
  --test-seed 1 --variants --reference "$M/detector/detector.onnx"
[ -f "$X/eval_obj/dataset.json" ] || $G --config "$M/dataset_eval/dataset.json" --object-negatives 1.0 --n 1 \
  --test-n 400 --workers 2 --out "$X/eval_obj" --no-progress
.venv/bin/python - "$M" "$X" <<'PY'
import json, os, sys
from pathlib import Path
from gatevision.pipeline import combine_datasets
M, X = Path(sys.argv[1]), Path(sys.argv[2])
src, dst = X / "eval_obj", X / "eval_obj_framed"  # the framed negatives of the object split alone
if not dst.exists():
    for d in ("images/test", "labels/test"):
        (dst / d).mkdir(parents=True)
    for line in open(src / "manifest.jsonl"):
        r = json.loads(line)
        if r["kind"] == "negative_object":
            stem = f"{r['index']:06d}"
            img = next((src / "images/test").glob(stem + ".*"))
            os.link(img, dst / "images/test" / img.name)
            os.link(src / "labels/test" / f"{stem}.txt", dst / "labels/test" / f"{stem}.txt")
    (dst / "data.yaml").write_text("train: images/test\nval: images/test\nnc: 1\nnames: ['gate']\n")
if not (X / "dataset_combined").exists():  # the pipeline's own training folder plus the paper-look far images
    print(combine_datasets(X / "dataset_combined", train=[("near", M / "dataset"), ("far", M / "dataset_far"),
                                                          ("obj", M / "dataset_object"), ("farpaper", X / "dataset_far_paper")],
                           test=[("far", M / "dataset_far")]))
PY
[ -f "$X/detector_far/summary.json" ] || $Y --config "$M/detector_far/train_config.json" --data "$X/dataset_combined" \
  --eval-data "$X/dataset_combined" --init-from "$M/detector_base/best.pt" --out "$X/detector_far" --no-progress
[ -f "$X/detector/summary.json" ] || $Y --config "$M/detector/train_config.json" --data "$X/dataset_combined" \
  --eval-data "$X/dataset_combined" --init-from "$X/detector_far/best.pt" --out "$X/detector" --no-progress
[ -f "$X/detector/detector.onnx" ] || .venv/bin/gatevision-export-onnx --weights "$X/detector/best.pt" \
  --out "$X/detector/detector.onnx" > /dev/null
md5sum "$M/detector/detector.onnx" "$X/detector/detector.onnx" | tee "$R/md5.txt"
for TAG in main farpaper; do
  DET=$M/detector/detector.onnx; [ $TAG = farpaper ] && DET=$X/detector/detector.onnx
  for S in dataset_eval_paper dataset_eval dataset_eval_far; do
    $Y eval --weights "$DET" --data "$M/$S" --json "$R/${TAG}__$S.json" > /dev/null
  done
  $Y eval --weights "$DET" --data "$X/eval_far_paper" --json "$R/${TAG}__eval_far_paper.json" > /dev/null
  $Y eval --weights "$DET" --data "$X/abl/test_all_on" --json "$R/${TAG}__randomized.json" > /dev/null
  $Y eval --weights "$DET" --data "$X/eval_obj_framed" --json "$R/${TAG}__framed.json" > /dev/null
  [ -f "$R/servo_hard_$TAG.json" ] || { .venv/bin/gatevision-nav eval --policy servo --features bbox --detector "$DET" \
    --start hard --episodes 50 --seed 100000 --out "$X/servo_hard_$TAG" > /dev/null &&
    cp "$X"/servo_hard_$TAG/eval_*.json "$R/servo_hard_$TAG.json"; }
done
python3 "$R/table.py"
