#!/usr/bin/env bash
# The hard start's far search, detector side and controller side (issues 8 and 11). Session 6
# found every hard-start failure starts >= 12.4 m from the gate, beyond the 3-9 m range the
# detector is trained on; a detector trained from scratch on 3-16 m lifted the servo to 0.96 on
# `hard` but lost 5 points of IoU on the 3-9 m split (0.783). This fine-tunes the shipped
# detector (weights/detector.pt, `gatevision-train-yolo --init-from`) on 3-16 m data instead,
# scores it on both seed-1 splits, runs the servo baselines on the hard start with it, and
# distills a bbox student with it from the sweeping servo on a unity + hard start mix.
#
#   bash scripts/far_hard_start.sh                  (~45 min on 2 cores; resumable: rerun it)
#   OUT=runs/far13 STEPS=1500 STUDENTS="bbox basic-bb" SEED=0 bash scripts/far_hard_start.sh
#   SHARE=runs/far13 OUT=runs/far14_t96 STUDENTS=bbox DISTILL_ARGS="--tbptt 96" bash scripts/far_hard_start.sh
#     (SHARE: reuse another run's datasets, fine-tuned detector, detector scores and servo runs;
#      DISTILL_ARGS: extra flags for the students' `gatevision-nav distill`;
#      TEACHER: the students' teacher, default servo-detector)
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
OUT=${OUT:-runs/far_hard}
FAR=${FAR:-"3 16"}
STEPS=${STEPS:-1500}
STUDENTS=${STUDENTS:-bbox}
SEED=${SEED:-0}
EVAL_SEED=${EVAL_SEED:-100000}
SHARE=${SHARE:-}
DISTILL_ARGS=${DISTILL_ARGS:-}
TEACHER=${TEACHER:-servo-detector}
mkdir -p "$OUT"
if [ -n "$SHARE" ]; then  # link what does not depend on the students' seed or recipe
  for item in dataset eval_far eval_near detector servo_hard servo_sweep_hard \
      det_shipped_on_near.json det_shipped_on_far.json det_far_on_near.json det_far_on_far.json; do
    [ -e "$SHARE/$item" ] || { echo "SHARE=$SHARE has no $item: run the study there first" >&2; exit 1; }
    [ -e "$OUT/$item" ] || ln -s "$(realpath "$SHARE/$item")" "$OUT/$item"
  done
fi
done_or() { [ -f "$1/DONE" ]; }

# 1. data: the main job's datasets (4000 + 400 images, seed 0; the seed-1 test split) at 3-16 m,
#    and the 3-9 m seed-1 split the detector must keep (issue 9: >= 0.80 mean IoU)
done_or "$OUT/dataset" || { "$BIN/gatevision-datagen" --n 4000 --test-n 400 --seed 0 --distance $FAR \
  --workers 2 --out "$OUT/dataset" --no-progress; touch "$OUT/dataset/DONE"; }
done_or "$OUT/eval_far" || { "$BIN/gatevision-datagen" --n 1 --test-n 400 --seed 1 --distance $FAR \
  --workers 2 --out "$OUT/eval_far" --no-progress; touch "$OUT/eval_far/DONE"; }
done_or "$OUT/eval_near" || { "$BIN/gatevision-datagen" --n 1 --test-n 400 --seed 1 \
  --workers 2 --out "$OUT/eval_near" --no-progress; touch "$OUT/eval_near/DONE"; }

# 2. fine-tune the shipped detector on the far data (cpu preset, fresh Adam, STEPS steps)
[ -f "$OUT/detector/detector.onnx" ] || {
  "$BIN/gatevision-train-yolo" --preset cpu --init-from weights/detector.pt --steps "$STEPS" --seed "$SEED" \
    --data "$OUT/dataset" --out "$OUT/detector" --resume --no-progress
  "$BIN/gatevision-export-onnx" --weights "$OUT/detector/best.pt" --out "$OUT/detector/detector.onnx"; }
DET="$OUT/detector/detector.onnx"

# 3. both detectors on both seed-1 splits
for det in shipped far; do
  onnx=weights/detector.onnx; [ $det = far ] && onnx=$DET
  for split in near far; do
    [ -f "$OUT/det_${det}_on_${split}.json" ] || "$BIN/gatevision-train-yolo" eval --weights "$onnx" \
      --data "$OUT/eval_$split" --split test --json "$OUT/det_${det}_on_${split}.json"
  done
done

# 4. the servo baselines on the hard start with the far detector (50 seeded episodes)
ev() {  # name start episodes args...
  local name=$1 start=$2 n=$3; shift 3
  done_or "$OUT/$name" || { "$BIN/gatevision-nav" eval "$@" --detector "$DET" --start "$start" --episodes "$n" \
    --seed "$EVAL_SEED" --out "$OUT/$name"; touch "$OUT/$name/DONE"; }
}
ev servo_hard hard 50 --policy servo --features bbox
ev servo_sweep_hard hard 50 --policy servo-sweep --features bbox

# 5. students distilled with the far detector from the sweeping servo on a unity + hard mix
#    (session 10's recipe, docs/RESULTS.md), scored on hard (50) and unity (100)
for f in $STUDENTS; do
  [ -f "$OUT/$f/student.zip" ] || "$BIN/gatevision-nav" distill --features "$f" --teacher "$TEACHER" \
    --teacher-search sweep --start unity --randomize hard-start --detector "$DET" --rounds 8 \
    --episodes-per-round 40 --seed "$SEED" --out "$OUT/$f" --no-progress --resume $DISTILL_ARGS
  model="$OUT/$f/best_student.zip"; [ -f "$model" ] || model="$OUT/$f/student.zip"
  ev "${f}_hard" hard 50 --model "$model"
  ev "${f}_unity" unity 100 --model "$model"
done
echo "far hard-start study done: $OUT"
