#!/usr/bin/env bash
# Session 51: the main job's three detector trainings by hand at width 0.5 (the `cpu` preset's is 0.25), with session
# 48's fresh-clone run's own configs (M's train_config.json files: steps, learning rates, time caps, selection) and
# data (M's dataset/ and dataset_combined/: the mixed look, far images, framed negatives), training seed SEED (0 by
# default, as M's; SEED=1 X=/tmp/s51/w05_s1 for the second), then the ONNX export. Needs M:
# bash benchmarks/results/main_job_s48/commands.sh. Idempotent: a finished stage is skipped.
set -euo pipefail
M=${M:-/tmp/fresh_s48/runs/main}
X=${X:-/tmp/s51/w05}
W=${W:-0.5}
SEED=${SEED:-0}
Y=.venv/bin/gatevision-train-yolo
mkdir -p "$X"
[ -f "$X/detector_base/summary.json" ] || $Y --config "$M/detector_base/train_config.json" --width "$W" --seed "$SEED" \
  --data "$M/dataset" --eval-data "$M/dataset" --out "$X/detector_base" --no-progress
[ -f "$X/detector_far/summary.json" ] || $Y --config "$M/detector_far/train_config.json" --width "$W" --seed "$SEED" \
  --data "$M/dataset_combined" --eval-data "$M/dataset_combined" --init-from "$X/detector_base/best.pt" \
  --out "$X/detector_far" --no-progress
[ -f "$X/detector/summary.json" ] || $Y --config "$M/detector/train_config.json" --width "$W" --seed "$SEED" \
  --data "$M/dataset_combined" --eval-data "$M/dataset_combined" --init-from "$X/detector_far/best.pt" \
  --out "$X/detector" --no-progress
[ -f "$X/detector/detector.onnx" ] || .venv/bin/gatevision-export-onnx --weights "$X/detector/best.pt" \
  --out "$X/detector/detector.onnx" > /dev/null
md5sum "$X/detector/detector.onnx"
