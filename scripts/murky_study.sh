#!/bin/bash
# Issue 11 / 9: a detector for murky water. The cpu preset at the main job's budget (3000 steps,
# seed 0) on 4000 + 400 images of the full Jerlov range with visibility-aware labels
# (--min-contrast 0.007: a gate lost in the haze is a negative), judged on a seed-1 split of
# the same water AND on the main job's clear-water seed-1 split (runs/main/dataset_eval), against
# the main job's detector on both. Then the robustness suite's nominal and murky conditions
# (30 seeded episodes each, seeds 300000...) for the servo and the shipped bbox student with each
# detector (the main detector on the murky condition in the same run, for the comparison).
#   bash scripts/murky_study.sh [OUT]     (resumable: finished steps are kept)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-runs/murky}
BIN=${BIN:-.venv/bin}
MAIN_DET=${MAIN_DET:-runs/main/detector/detector.onnx}
MAIN_EVAL=${MAIN_EVAL:-runs/main/dataset_eval}
WATER="--water-range full --min-contrast 0.007"
mkdir -p "$OUT"
[ -f "$OUT/data/manifest.jsonl" ] && [ "$(wc -l < "$OUT/data/manifest.jsonl")" -ge 4400 ] || \
  $BIN/gatevision-datagen $WATER --n 4000 --test-n 400 --seed 0 --workers 2 --out "$OUT/data" --no-progress
[ -f "$OUT/eval/manifest.jsonl" ] && [ "$(wc -l < "$OUT/eval/manifest.jsonl")" -ge 401 ] || \
  $BIN/gatevision-datagen $WATER --n 1 --test-n 400 --seed 1 --workers 2 --out "$OUT/eval" --no-progress
[ -f "$OUT/det/summary.json" ] || \
  $BIN/gatevision-train-yolo --data "$OUT/data" --out "$OUT/det" --preset cpu --steps 3000 --seed 0 --max-minutes 45 \
    --no-progress $([ -f "$OUT/det/last.pt" ] && echo --resume)
[ -f "$OUT/det/detector.onnx" ] || \
  $BIN/gatevision-export-onnx --weights "$OUT/det/best.pt" --out "$OUT/det/detector.onnx"
for det in murky main; do
  path=$([ $det = murky ] && echo "$OUT/det/detector.onnx" || echo "$MAIN_DET")
  for split in murky clear; do
    data=$([ $split = murky ] && echo "$OUT/eval" || echo "$MAIN_EVAL")
    [ -f "$OUT/det_${det}_on_${split}.json" ] || \
      $BIN/gatevision-train-yolo eval --weights "$path" --data "$data" --json "$OUT/det_${det}_on_${split}.json" \
        > "$OUT/det_${det}_on_${split}.txt"
  done
done
[ -f "$OUT/robust_murky_det/robust.json" ] || \
  $BIN/gatevision-nav eval --suite robust --controllers servo bbox --detector "$OUT/det/detector.onnx" \
    --conditions nominal murky --episodes 30 --out "$OUT/robust_murky_det" > "$OUT/robust_murky_det.log" 2>&1
[ -f "$OUT/robust_main_det/robust.json" ] || \
  $BIN/gatevision-nav eval --suite robust --controllers servo bbox --detector "$MAIN_DET" \
    --conditions murky --episodes 30 --out "$OUT/robust_main_det" > "$OUT/robust_main_det.log" 2>&1
echo done > "$OUT/DONE"
