#!/usr/bin/env bash
# Issue 11's `murky` cell, detector side: in coastal 3C / 5C water the gate's contrast is gone
# beyond ~2-3 m (session 18's range table), and the shipped detector, trained on whole gates 3-16
# m away, reads nothing closer than ~2.7 m, where the square camera sees only the top bar and
# panel. So no range is left at which it can see a 5C gate. This fine-tunes the shipped detector
# on close views in the full Jerlov range, labelled by visibility (gates lost in the haze are
# negatives; the box of a cut-off gate is the visible part, as datagen always labels), mixed
# half and half with the clear 3-16 m data it was fine-tuned on (so it keeps them), then scores it
# against the shipped one on three seed-1 splits (3-9 m clear: issue 9's >= 0.80 floor; 3-16 m
# clear; close murky), on `scripts/murky_range.py`, and in the suite's murky / nominal / hard-start
# cells for the servo and the shipped bbox student with both reflex layers (plus the murky cells
# with the shipped detector, for the paired comparison on the same seeds). Resumable: rerun it.
#
#   bash scripts/murky_close.sh        (30.6 min on session 21's 2 cores; one training seed, 0)
#   OUT=runs/murky_close STEPS=1000 NEAR="1.2 6" VIS=0.6 EPISODES=30 bash scripts/murky_close.sh
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
PY=${PY:-.venv/bin/python}
OUT=${OUT:-runs/murky_close}
STEPS=${STEPS:-1000}
NEAR=${NEAR:-"1.2 6"}
VIS=${VIS:-0.6}
N=${N:-2000}
TEST_N=${TEST_N:-400}
INIT=${INIT:-weights/detector.pt}
SHIPPED=${SHIPPED:-weights/detector.onnx}
EPISODES=${EPISODES:-30}
CONTROLLERS=${CONTROLLERS:-"servo bbox+escape+star"}
CONDITIONS=${CONDITIONS:-"murky nominal hard-start"}
MURKY="--water-range full --min-visibility $VIS --invisible-gates negative"
mkdir -p "$OUT"
done_or() { [ -f "$1/DONE" ]; }
gen() {  # folder args...
  local dir=$1; shift
  done_or "$OUT/$dir" || { "$BIN/gatevision-datagen" "$@" --workers 2 --out "$OUT/$dir" --no-progress > "$OUT/$dir.log" \
   ; touch "$OUT/$dir/DONE"; }
}

# 1. data: close views in the full Jerlov range, and the clear 3-16 m data of weights/detector.pt's
#    fine-tune (scripts/far_hard_start.sh: the same seed, so its first N images); seed-1 test splits
gen close $MURKY --distance $NEAR --n "$N" --test-n "$TEST_N" --seed 0
gen far --distance 3 16 --n "$N" --test-n 1 --seed 0
gen eval_close $MURKY --distance $NEAR --n 1 --test-n "$TEST_N" --seed 1
gen eval_far --distance 3 16 --n 1 --test-n "$TEST_N" --seed 1
gen eval_near --n 1 --test-n "$TEST_N" --seed 1

# 2. the training folder: both training splits linked side by side (YOLO layout), the close test split
done_or "$OUT/mix" || {
  rm -rf "$OUT/mix"
  for part in close far; do
    for kind in images labels; do
      mkdir -p "$OUT/mix/$kind/train" "$OUT/mix/$kind/test"
      for f in "$OUT/$part/$kind/train/"*; do ln -s "$(realpath "$f")" "$OUT/mix/$kind/train/${part}_$(basename "$f")"; done
    done
  done
  for kind in images labels; do
    for f in "$OUT/close/$kind/test/"*; do ln -s "$(realpath "$f")" "$OUT/mix/$kind/test/$(basename "$f")"; done
  done
  cp "$OUT/close/dataset.json" "$OUT/mix/dataset.json"  # the camera (square) the model records
  touch "$OUT/mix/DONE"; }

# 3. fine-tune the shipped detector (cpu preset, fresh Adam, STEPS steps)
[ -f "$OUT/det/detector.onnx" ] || {
  "$BIN/gatevision-train-yolo" --preset cpu --init-from "$INIT" --steps "$STEPS" --seed 0 --data "$OUT/mix" \
    --out "$OUT/det" --resume --no-progress
  "$BIN/gatevision-export-onnx" --weights "$OUT/det/best.pt" --out "$OUT/det/detector.onnx"; }
DET="$OUT/det/detector.onnx"

# 4. both detectors on the three seed-1 splits, and the range table in the suite's murky water
for det in close shipped; do
  onnx=$DET; [ $det = shipped ] && onnx=$SHIPPED
  for split in near far close; do
    [ -f "$OUT/det_${det}_on_${split}.json" ] || "$BIN/gatevision-train-yolo" eval --weights "$onnx" \
      --data "$OUT/eval_$split" --split test --json "$OUT/det_${det}_on_${split}.json" > "$OUT/det_${det}_on_${split}.txt"
  done
done
[ -f "$OUT/range.json" ] || "$PY" scripts/murky_range.py --detector "$SHIPPED" "$DET" \
  --distances 1.2 1.5 2 2.5 3 4 5 6 --json "$OUT/range.json" --png "$OUT/range.png"

# 5. the suite's cells with the new detector, and the murky cells with the shipped one
[ -f "$OUT/suite_close/robust.json" ] || "$BIN/gatevision-nav" eval --suite robust --controllers $CONTROLLERS \
  --detector "$DET" --conditions $CONDITIONS --episodes "$EPISODES" --out "$OUT/suite_close"
[ -f "$OUT/suite_shipped/robust.json" ] || "$BIN/gatevision-nav" eval --suite robust --controllers $CONTROLLERS \
  --detector "$SHIPPED" --conditions murky --episodes "$EPISODES" --out "$OUT/suite_shipped"
echo "murky close-range study done: $OUT"
