#!/usr/bin/env bash
# Issue 11: the camera decision with a detector AND controllers of each camera. Session 4 compared
# detectors only (the servo's gains were the square camera's); session 18 found that the square
# 62-deg view takes the 3.2 m gate in only from 2.7 m, where turbid water has hidden it. This
# builds the paper camera's counterparts of the shipped square models and scores them on the
# same seeds:
#   1. 4000 + 400 paper-camera images (1280x720-like 16:9 view squeezed into the square image,
#      `--camera paper`), the gate 1.5-16 m away (the paper view fits the whole gate from 1.5 m,
#      as the square one does from 2.7 m), seed 0; seed-1 test splits at 1.5-16 m and 3-9 m;
#   2. the shipped far detector (runs/far13, square, 3-16 m) fine-tuned on them (cpu preset,
#      fresh Adam, STEPS steps; `--init-from` onto another camera records the new camera);
#   3. the servo (which reads boxes in the square camera's terms: ServoConfig.view_scale) on
#      the hard (50) and unity (100) starts with it;
#   4. students distilled by the shipped bbox recipe (session 16: servo-gated teacher, sweep
#      search, unity + hard starts, detector faults, BPTT 96, 8 rounds x 40 episodes), scored
#      on hard (50) and unity (100);
#   5. the robustness suite's CONDITIONS for the servo and the students (+escape+star) with the
#      paper camera (cells in $OUT/suite/cells/paper since session 20, report $OUT/suite/robust_paper.md).
# Resumable: rerun it. ~45 min on 2 cores for bbox alone.
#
#   bash scripts/paper_camera.sh
#   OUT=runs/pcam19 STUDENTS="bbox basic-bb" SEED=1 CONDITIONS="nominal murky" bash scripts/paper_camera.sh
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
OUT=${OUT:-runs/pcam}
INIT=${INIT:-runs/far13/detector/best.pt}
STEPS=${STEPS:-1500}
STUDENTS=${STUDENTS:-bbox}
SEED=${SEED:-1}
EVAL_SEED=${EVAL_SEED:-100000}
CONDITIONS=${CONDITIONS:-"nominal murky low-light hard-start detector-faults obstacle"}
[ -f "$INIT" ] || { echo "INIT=$INIT not found: the square far detector to fine-tune (scripts/far_hard_start.sh)" >&2; exit 1; }
mkdir -p "$OUT"
done_or() { [ -f "$1/DONE" ]; }
CAM="--camera paper"

# 1. data
done_or "$OUT/dataset" || { "$BIN/gatevision-datagen" --n 4000 --test-n 400 --seed 0 --distance 1.5 16 $CAM \
  --workers 2 --out "$OUT/dataset" --no-progress; touch "$OUT/dataset/DONE"; }
done_or "$OUT/eval_far" || { "$BIN/gatevision-datagen" --n 1 --test-n 400 --seed 1 --distance 1.5 16 $CAM \
  --workers 2 --out "$OUT/eval_far" --no-progress; touch "$OUT/eval_far/DONE"; }
done_or "$OUT/eval_near" || { "$BIN/gatevision-datagen" --n 1 --test-n 400 --seed 1 $CAM \
  --workers 2 --out "$OUT/eval_near" --no-progress; touch "$OUT/eval_near/DONE"; }

# 2. the detector
[ -f "$OUT/detector/detector.onnx" ] || {
  "$BIN/gatevision-train-yolo" --preset cpu --init-from "$INIT" --steps "$STEPS" --seed 0 \
    --data "$OUT/dataset" --out "$OUT/detector" --resume --no-progress
  "$BIN/gatevision-export-onnx" --weights "$OUT/detector/best.pt" --out "$OUT/detector/detector.onnx"; }
DET="$OUT/detector/detector.onnx"
for split in near far; do
  [ -f "$OUT/det_on_${split}.json" ] || "$BIN/gatevision-train-yolo" eval --weights "$DET" \
    --data "$OUT/eval_$split" --split test --json "$OUT/det_on_${split}.json"
done

# 3. the servo
ev() {  # name start episodes args...
  local name=$1 start=$2 n=$3; shift 3
  done_or "$OUT/$name" || { "$BIN/gatevision-nav" eval "$@" --detector "$DET" --start "$start" --episodes "$n" \
    --seed "$EVAL_SEED" --out "$OUT/$name"; touch "$OUT/$name/DONE"; }
}
ev servo_hard hard 50 --policy servo --features bbox $CAM
ev servo_unity unity 100 --policy servo --features bbox $CAM

# 4. the students
suite=("servo")
for f in $STUDENTS; do
  [ -f "$OUT/$f/student.zip" ] || "$BIN/gatevision-nav" distill --features "$f" --teacher servo-gated \
    --teacher-search sweep --start unity --randomize hard-start detector-faults --tbptt 96 --detector "$DET" \
    $CAM --rounds 8 --episodes-per-round 40 --seed "$SEED" --out "$OUT/$f" --no-progress --resume
  model="$OUT/$f/best_student.zip"; [ -f "$model" ] || model="$OUT/$f/student.zip"
  [ -f "$OUT/${f}_paper.zip" ] || cp "$model" "$OUT/${f}_paper.zip"  # the suite's label: <features>_paper
  ev "${f}_hard" hard 50 --model "$OUT/${f}_paper.zip"
  ev "${f}_unity" unity 100 --model "$OUT/${f}_paper.zip"
  suite+=("$OUT/${f}_paper.zip" "$OUT/${f}_paper.zip+escape+star")
done

# 5. the suite
"$BIN/gatevision-nav" eval --suite robust --controllers "${suite[@]}" --detector "$DET" $CAM \
  --conditions $CONDITIONS --out "$OUT/suite"
echo "paper-camera study done: $OUT"
