#!/bin/bash
# Issue 11: the paper's camera (16:9 squeezed) vs the square one, measured the main job's way.
# Detector: the cpu preset at the main job's budget (3000 steps, seed 0) on 4000 + 400 images
# rendered with --camera paper, checkpoint chosen on its own test split, judged on a seed-1
# split of the same camera. The square detector is the main job's (runs/main/detector; since
# session 40 runs/main/detector_base, its 3-9 m detector before the far fine-tune). Since session 38
# the main job's look is `mixed` and this script's datagen the paper look: run the main job with
# --look paper --detector-far-steps 0 for the like-for-like comparison of session 12.
# Controller: the visual servo with each detector, hard start (gate out of view), 50 seeded
# episodes (seeds 100000...), the same seeds for both cameras.
#   bash scripts/camera_study.sh [OUT]     (resumable: finished steps are kept)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-runs/cam}
BIN=${BIN:-.venv/bin}
mkdir -p "$OUT"
SQUARE=runs/main/detector/detector.onnx; [ -d runs/main/detector_base ] && SQUARE=runs/main/detector_base/detector.onnx
[ -f "$OUT/paper_data/dataset.json" ] && [ -f "$OUT/paper_data/manifest.jsonl" ] && \
  [ "$(wc -l < "$OUT/paper_data/manifest.jsonl")" -ge 4400 ] || \
  $BIN/gatevision-datagen --camera paper --n 4000 --test-n 400 --seed 0 --workers 2 --out "$OUT/paper_data" --no-progress
[ -f "$OUT/paper_eval/manifest.jsonl" ] && [ "$(wc -l < "$OUT/paper_eval/manifest.jsonl")" -ge 401 ] || \
  $BIN/gatevision-datagen --camera paper --n 1 --test-n 400 --seed 1 --workers 2 --out "$OUT/paper_eval" --no-progress
[ -f "$OUT/paper_det/summary.json" ] || \
  $BIN/gatevision-train-yolo --data "$OUT/paper_data" --out "$OUT/paper_det" --preset cpu --steps 3000 --seed 0 --max-minutes 45 \
    --no-progress $([ -f "$OUT/paper_det/last.pt" ] && echo --resume)
[ -f "$OUT/paper_det/detector.onnx" ] || \
  $BIN/gatevision-export-onnx --weights "$OUT/paper_det/best.pt" --out "$OUT/paper_det/detector.onnx"
$BIN/gatevision-train-yolo eval --weights "$OUT/paper_det/detector.onnx" --data "$OUT/paper_eval" \
  --json "$OUT/det_paper.json" > "$OUT/det_paper.txt"
$BIN/gatevision-train-yolo eval --weights "$SQUARE" --data runs/main/dataset_eval \
  --json "$OUT/det_square.json" > "$OUT/det_square.txt"
for cam in paper square; do
  det=$([ $cam = paper ] && echo "$OUT/paper_det/detector.onnx" || echo "$SQUARE")
  [ -f "$OUT/servo_$cam/eval_servo-${cam}_hard-start.json" ] || \
    $BIN/gatevision-nav eval --policy servo --features bbox --detector "$det" --camera $cam --start hard \
      --episodes 50 --seed 100000 --out "$OUT/servo_$cam" --name servo-$cam > "$OUT/servo_$cam.log" 2>&1
done
echo done > "$OUT/DONE"
