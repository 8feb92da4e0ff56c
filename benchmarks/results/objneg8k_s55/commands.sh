#!/usr/bin/env bash
# Session 55 (issue 9): the main job's detector recipe with twice the framed negatives in its far and last fine-tunes
# (`--detector-object-n 8000`: 8000 images of the training look, every 'gate removed' negative framed on another pool
# object, 2000 framed of 16000 training images; the default 4000 gives 1000 of 12000). Staged on session 54's fresh-clone
# main job M (`bash benchmarks/results/main_job_s54/commands.sh`): its base detector, data and fine-tune configs; only
# the framed data grows (extend.py). SEED: the fine-tunes' training seed (0 = the main job's). Then every detector is
# scored on M's seed-1 splits and on the 1600-image seed-1 split with framed negatives (calibration_s53's W/framed_seed1),
# each at its own saved threshold and at fixed thresholds (score.py).
set -euo pipefail
M=${M:-/tmp/fresh_s54/runs/main}
X=${X:-/tmp/s55/obj8k}
SEED=${SEED:-0}
FR=${FR:-/tmp/s54/cal/framed_seed1}
R=benchmarks/results/objneg8k_s55
Y=.venv/bin/gatevision-train-yolo
[ -f "$FR/dataset.json" ] || { echo "no $FR: run benchmarks/results/calibration_s53/commands.sh first (W=$(dirname "$FR"))"; exit 1; }
.venv/bin/python $R/extend.py --run "$M" --out "$X"
F=$X/far_s$SEED; P=$X/polish_s$SEED
done_at() { [ -f "$1/best.pt" ] && [ -f "$1/eval.csv" ] && [ "$(tail -1 "$1/eval.csv" | cut -d, -f1)" = "$2" ]; }
done_at "$F" 1500 || $Y --config "$M/detector_far/train_config.json" --data "$X/dataset_combined" \
  --eval-data "$M/dataset_combined" --init-from "$M/detector_base/best.pt" --seed "$SEED" --out "$F" --no-progress \
  $([ -f "$F/last.pt" ] && echo --resume)
done_at "$P" 500 || $Y --config "$M/detector/train_config.json" --data "$X/dataset_combined" \
  --eval-data "$M/dataset_combined" --init-from "$F/best.pt" --seed "$SEED" --out "$P" --no-progress \
  $([ -f "$P/last.pt" ] && echo --resume)
[ -f "$P/detector.onnx" ] || .venv/bin/gatevision-export-onnx --weights "$P/best.pt" --out "$P/detector.onnx" > /dev/null
DETS="main=$M/detector/detector.onnx"
for s in 0 1 2; do [ -f "$X/polish_s$s/detector.onnx" ] && DETS="$DETS obj8k_s$s=$X/polish_s$s/detector.onnx"; done
[ -z "${CONTROL:-}" ] || DETS="$DETS $CONTROL"
.venv/bin/python $R/score.py $DETS --run "$M" --framed "$FR" --json "$R/scores.json" --table "$R/table.md"
