#!/usr/bin/env bash
# Does the hard start fail on the detector's range? The main job's detector trains on gates
# 3-9 m away (the Unity project's range, DatagenConfig.distance); the hard start puts the
# vehicle 5-15 m from the gate (up to 5 m aside). This trains the same detector (same data
# config, same training config, same seeds) on gates 3-16 m away and runs the servo and the
# shipped bbox student with each detector on the same hard-start seeds, plus the servo on the
# unity start and both detectors on the 3-9 m and 3-16 m seed-1 test splits.
#
#   bash scripts/far_detector.sh            (after the main job: needs runs/main)
#   MAIN=runs/main OUT=runs/far bash scripts/far_detector.sh
#   SKIP_MAIN=1 ...   skips the main detector's hard-start evals (docs/RESULTS.md's start-preset table
#                     has them: same seeds, same detector)
# Since session 40 the main job's detector/ is fine-tuned on far gates; its 3-9 m detector is
# detector_base/, which this script then uses as "main" (train config and rows).
# ~45 minutes on 2 cores (datagen 4400 images, 3000 detector steps, 5 x 50 episodes).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
MAIN=${MAIN:-runs/main}
OUT=${OUT:-runs/far}
FAR=${FAR:-"3 16"}
EPISODES=${EPISODES:-50}
SEED=${SEED:-100000}
mkdir -p "$OUT"
DETM="$MAIN/detector"; [ -d "$MAIN/detector_base" ] && DETM="$MAIN/detector_base"  # the 3-9 m detector

# 1. the far-range data: the main job's dataset config with only the distance range changed
[ -f "$OUT/dataset/dataset.json" ] && [ -f "$OUT/dataset/DONE" ] || {
  "$BIN/gatevision-datagen" --config "$MAIN/dataset/dataset.json" --distance $FAR --out "$OUT/dataset" \
    --workers 2; touch "$OUT/dataset/DONE"; }
[ -f "$OUT/dataset_eval/DONE" ] || {
  "$BIN/gatevision-datagen" --config "$MAIN/dataset_eval/dataset.json" --distance $FAR --out "$OUT/dataset_eval" \
    --workers 2; touch "$OUT/dataset_eval/DONE"; }

# 2. the same detector training on it (the main job's train_config.json, new data folders)
[ -f "$OUT/detector/detector.onnx" ] || {
  "$BIN/gatevision-train-yolo" --config "$DETM/train_config.json" --data "$OUT/dataset" \
    --eval-data "$OUT/dataset" --out "$OUT/detector" --resume
  "$BIN/gatevision-export-onnx" --weights "$OUT/detector/best.pt" --out "$OUT/detector/detector.onnx"; }

# 3. both detectors on both seed-1 test splits
for det in main far; do
  onnx="$DETM/detector.onnx"; [ $det = far ] && onnx="$OUT/detector/detector.onnx"
  for split in near far; do
    data="$MAIN/dataset_eval"; [ $split = far ] && data="$OUT/dataset_eval"
    [ -f "$OUT/det_${det}_on_${split}.json" ] || "$BIN/gatevision-train-yolo" eval --weights "$onnx" --data "$data" \
      --split test --json "$OUT/det_${det}_on_${split}.json"
  done
done

# 4. controllers with each detector, same seeds
run() {  # name start detector args...
  local name=$1 start=$2 onnx=$3; shift 3
  [ -f "$OUT/$name/DONE" ] && return
  "$BIN/gatevision-nav" eval "$@" --detector "$onnx" --start "$start" --episodes "$EPISODES" --seed "$SEED" \
    --out "$OUT/$name"; touch "$OUT/$name/DONE"
}
for det in main far; do
  [ $det = main ] && [ "${SKIP_MAIN:-0}" = 1 ] && continue
  onnx="$DETM/detector.onnx"; [ $det = far ] && onnx="$OUT/detector/detector.onnx"
  run "servo_hard_$det" hard "$onnx" --policy servo --features bbox
  run "bbox_hard_$det" hard "$onnx" --model weights/controller_bbox.zip
done
run servo_unity_far unity "$OUT/detector/detector.onnx" --policy servo --features bbox
echo "far-detector study done: $OUT"
