#!/usr/bin/env bash
# Issues 11 / 9: a detector for murky water. The robustness suite's `murky` condition (Jerlov III,
# 1C, 3C, 5C) is the one cell where the servo and the shipped bbox student fall to 0.43: the
# shipped detector saw Jerlov I-II only. This fine-tunes the shipped detector
# (`gatevision-train-yolo --init-from weights/detector.pt`, cpu preset, fresh Adam) on 4000 + 400
# paper-look images of the full Jerlov range labelled by visibility (`--min-visibility
# $VIS --invisible-gates negative`: a gate lost in the haze is a negative, a faint one stays a
# positive; threshold chosen by eye on docs/visibility_paper_full.jpg), scores it and the shipped
# detector on a murky-range and a clear seed-1 split, then runs the suite's nominal and murky
# conditions for the servo, the sweeping servo and the shipped bbox student with the new detector
# (and murky with the shipped one, for the paired comparison). Resumable: rerun it.
#
#   bash scripts/murky_study.sh              (~25 min on 2 cores; 16 min with STEPS=1000 CONTROLLERS="servo bbox")
#   OUT=runs/murky STEPS=1500 VIS=0.6 INIT=weights/detector.pt EPISODES=30 bash scripts/murky_study.sh
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
OUT=${OUT:-runs/murky}
STEPS=${STEPS:-1500}
VIS=${VIS:-0.6}
INIT=${INIT:-weights/detector.pt}
EPISODES=${EPISODES:-30}
SHIPPED=${SHIPPED:-weights/detector.onnx}
CONTROLLERS=${CONTROLLERS:-"servo servo-sweep bbox"}
WATER="--water-range full --min-visibility $VIS --invisible-gates negative"
mkdir -p "$OUT"
done_or() { [ -f "$1/DONE" ]; }

done_or "$OUT/data" || { $BIN/gatevision-datagen $WATER --n 4000 --test-n 400 --seed 0 --workers 2 \
  --out "$OUT/data" --no-progress; touch "$OUT/data/DONE"; }
done_or "$OUT/eval_murky" || { $BIN/gatevision-datagen $WATER --n 1 --test-n 400 --seed 1 --workers 2 \
  --out "$OUT/eval_murky" --no-progress; touch "$OUT/eval_murky/DONE"; }
done_or "$OUT/eval_clear" || { $BIN/gatevision-datagen --n 1 --test-n 400 --seed 1 --workers 2 \
  --out "$OUT/eval_clear" --no-progress; touch "$OUT/eval_clear/DONE"; }

[ -f "$OUT/det/detector.onnx" ] || {
  $BIN/gatevision-train-yolo --preset cpu --init-from "$INIT" --steps "$STEPS" --seed 0 --data "$OUT/data" \
    --out "$OUT/det" --resume --no-progress
  $BIN/gatevision-export-onnx --weights "$OUT/det/best.pt" --out "$OUT/det/detector.onnx"; }

for det in murky shipped; do
  path="$OUT/det/detector.onnx"; [ $det = shipped ] && path="$SHIPPED"
  for split in murky clear; do
    [ -f "$OUT/det_${det}_on_${split}.json" ] || $BIN/gatevision-train-yolo eval --weights "$path" \
      --data "$OUT/eval_$split" --split test --json "$OUT/det_${det}_on_${split}.json" > "$OUT/det_${det}_on_${split}.txt"
  done
done

[ -f "$OUT/robust_murky_det/robust.json" ] || $BIN/gatevision-nav eval --suite robust --controllers $CONTROLLERS \
  --detector "$OUT/det/detector.onnx" --conditions nominal murky --episodes "$EPISODES" --out "$OUT/robust_murky_det"
[ -f "$OUT/robust_shipped_det/robust.json" ] || $BIN/gatevision-nav eval --suite robust --controllers $CONTROLLERS \
  --detector "$SHIPPED" --conditions murky --episodes "$EPISODES" --out "$OUT/robust_shipped_det"
echo "murky study done: $OUT"
