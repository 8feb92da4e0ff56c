#!/usr/bin/env bash
# Session 55 (issue 9): the main job's two fine-tunes (far 1500 steps at 1e-3, last 500 at 1e-4) again with
# `--augment-strength strong` (Table 1's set plus water haze, sun flare, ISO noise, motion blur, colour jitter, CLAHE),
# on the main job's own data (M/dataset_combined: near, far and framed images), base detector, configs and training
# seed 0: it differs from M's detector only in the augmentation. Staged on session 54's fresh-clone main job M
# (`bash benchmarks/results/main_job_s54/commands.sh`); scored with session 55's score.py and by_object.py beside M's
# detector (and the obj8k detector when it is there) on the seed-1 splits and calibration_s53's framed split.
# AUG=paper: the same fine-tunes with Table 1's set, the control for another SEED (at SEED=0 it is M's own recipe);
# every detector made so far (strong_s*, paper_s*) is scored beside M's.
set -euo pipefail
M=${M:-/tmp/fresh_s54/runs/main}
AUG=${AUG:-strong}
X=${X:-/tmp/s55/$AUG}
SEED=${SEED:-0}
FR=${FR:-/tmp/s54/cal/framed_seed1}
R=benchmarks/results/strong_s55
Y=.venv/bin/gatevision-train-yolo
F=$X/far_s$SEED; P=$X/polish_s$SEED
done_at() { [ -f "$1/best.pt" ] && [ -f "$1/eval.csv" ] && [ "$(tail -1 "$1/eval.csv" | cut -d, -f1)" = "$2" ]; }
done_at "$F" 1500 || $Y --config "$M/detector_far/train_config.json" --data "$M/dataset_combined" \
  --eval-data "$M/dataset_combined" --init-from "$M/detector_base/best.pt" --augment-strength "$AUG" --seed "$SEED" \
  --out "$F" --no-progress $([ -f "$F/last.pt" ] && echo --resume)
done_at "$P" 500 || $Y --config "$M/detector/train_config.json" --data "$M/dataset_combined" \
  --eval-data "$M/dataset_combined" --init-from "$F/best.pt" --augment-strength "$AUG" --seed "$SEED" \
  --out "$P" --no-progress $([ -f "$P/last.pt" ] && echo --resume)
[ -f "$P/detector.onnx" ] || .venv/bin/gatevision-export-onnx --weights "$P/best.pt" --out "$P/detector.onnx" > /dev/null
DETS="main=$M/detector/detector.onnx"
for a in strong paper; do for s in 0 1 2; do
  [ -f "/tmp/s55/$a/polish_s$s/detector.onnx" ] && DETS="$DETS ${a}_s$s=/tmp/s55/$a/polish_s$s/detector.onnx"
done; done
[ -f "$P/detector.onnx" ] && case " $DETS " in *"=$P/detector.onnx "*) ;; *) DETS="$DETS ${AUG}_s$SEED=$P/detector.onnx";; esac
[ -f /tmp/s55/obj8k/polish_s0/detector.onnx ] && DETS="$DETS obj8k_s0=/tmp/s55/obj8k/polish_s0/detector.onnx"
.venv/bin/python benchmarks/results/objneg8k_s55/score.py $DETS --run "$M" --framed "$FR" --json "$R/scores.json" \
  --table "$R/table.md"
.venv/bin/python benchmarks/results/objneg8k_s55/by_object.py $DETS --framed "$FR" --json "$R/by_object.json" \
  > "$R/by_object.md"
