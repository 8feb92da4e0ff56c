#!/usr/bin/env bash
# A mixed-look detector that also sees far gates (issue 9). The main job's detector is trained on
# the mixed look at the generator's default 3-9 m; with it the servo passes 0.82 of 50 `hard`
# starts (gates 5-15 m away) against 0.98 with the shipped 3-16 m paper-look detector (session 38).
# A short fine-tune on 3000 far images alone (1000 steps) bought part of the range (0.88) and lost
# near quality (paper-look AP 0.963 -> 0.926). This one fine-tunes the main job's detector for
# STEPS steps on the main job's own 3-9 m training images *plus* FAR_N new mixed images at 3-16 m
# (another seed), so the near gates stay in the data (replay), and selects the checkpoint on a
# far test split. It scores the result on the main job's two seed-1 splits (mixed look, paper
# look), on a held-out 3-16 m mixed split (seed 1), and runs the servo on 50 `hard` starts.
#
#   MAIN=runs/main bash scripts/far_mixed_detector.sh     (33 min on 2 cores; rerun it to resume)
#   MAIN=/tmp/fresh/runs/main OUT=runs/far_mixed39 STEPS=1500 FAR_N=4000 SEED=0 bash scripts/far_mixed_detector.sh
#
# MAIN: a finished main job's folder (`bash run.sh` at the mixed default: dataset/, dataset_eval/,
# dataset_eval_paper/, detector/). Since session 40 the main job does this fine-tune itself
# (PipelineConfig.detector_far_steps) and keeps its 3-9 m detector in detector_base/: then that one
# is the detector fine-tuned and compared here (this script stays the way to vary the recipe). MAIN and OUT are relative to the current folder. A rerun into the
# same OUT with other FAR/FAR_N/FAR_SEED/STEPS/SEED is refused (OUT/params.txt). Each step is marked
# done only once its command has succeeded; a failed command stops the script. Ship the result with
#   python scripts/ship_weights.py --update --mixed-detector \
#     OUT/detector=OUT/det_on_mixed_seed1.json=OUT/det_on_paper_seed1.json
set -euo pipefail
shopt -s nullglob
MAIN=$(realpath -m "${MAIN:-runs/main}")
OUT=$(realpath -m "${OUT:-runs/far_mixed}")
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
FAR=${FAR:-"3 16"}
FAR_N=${FAR_N:-4000}
FAR_SEED=${FAR_SEED:-2}
STEPS=${STEPS:-1500}
SEED=${SEED:-0}
MAX_MINUTES=${MAX_MINUTES:-60}
EVAL_SEED=${EVAL_SEED:-100000}
DETM=detector; [ -d "$MAIN/detector_base" ] && DETM=detector_base  # the main job's 3-9 m detector
for item in dataset/dataset.json dataset/manifest.jsonl dataset/images/train dataset_eval/manifest.jsonl \
    dataset_eval_paper/manifest.jsonl $DETM/summary.json $DETM/train_config.json $DETM/best.pt \
    $DETM/detector.onnx; do
  [ -e "$MAIN/$item" ] || { echo "MAIN=$MAIN has no $item: run the main job there first (bash run.sh) and let its detector stage finish" >&2; exit 1; }
done
params="far=$FAR far_n=$FAR_N far_seed=$FAR_SEED steps=$STEPS seed=$SEED main=$MAIN"
mkdir -p "$OUT"
if [ -f "$OUT/params.txt" ]; then
  [ "$(cat "$OUT/params.txt")" = "$params" ] || {
    echo "OUT=$OUT was made with '$(cat "$OUT/params.txt")', not '$params': pick another OUT" >&2; exit 1; }
else
  echo "$params" > "$OUT/params.txt"
fi
done_or() { [ -f "$1/DONE" ]; }

# 1. data: FAR_N + 400 mixed images at 3-16 m (the main job's dataset config, another seed), and a
#    held-out 3-16 m mixed split at seed 1 for scoring (the selection split is the far test split)
if ! done_or "$OUT/far"; then
  "$BIN/gatevision-datagen" --config "$MAIN/dataset/dataset.json" --distance $FAR --n "$FAR_N" --test-n 400 \
    --seed "$FAR_SEED" --workers 2 --out "$OUT/far" --no-progress
  touch "$OUT/far/DONE"
fi
if ! done_or "$OUT/eval_far"; then
  "$BIN/gatevision-datagen" --config "$MAIN/dataset/dataset.json" --distance $FAR --n 1 --test-n 400 --seed 1 \
    --workers 2 --out "$OUT/eval_far" --no-progress
  touch "$OUT/eval_far/DONE"
fi

# 2. the training folder: the main job's 3-9 m training images and the far ones, as links (no copy);
#    its test split is the far one (checkpoint selection)
link() {  # src_dataset split prefix
  local src n=0; src=$(realpath "$1")
  for p in "$src/images/$2"/*; do
    local b; b=$(basename "$p"); ln -s "$p" "$OUT/combined/images/$2/$3_$b"
    ln -s "$src/labels/$2/${b%.*}.txt" "$OUT/combined/labels/$2/$3_${b%.*}.txt"; n=$((n + 1))
  done
  [ "$n" -gt 0 ] || { echo "$src/images/$2 has no images" >&2; exit 1; }
}
if ! done_or "$OUT/combined"; then
  rm -rf "$OUT/combined"
  for split in train test; do mkdir -p "$OUT/combined/images/$split" "$OUT/combined/labels/$split"; done
  link "$MAIN/dataset" train near
  link "$OUT/far" train far
  link "$OUT/far" test far
  cp "$OUT/far/dataset.json" "$OUT/combined/dataset.json"  # the camera check reads it; both sources share the camera
  printf 'near_*: %s/dataset (train)\nfar_*: %s/far (train, test)\n' "$MAIN" "$OUT" > "$OUT/combined/SOURCES.txt"
  touch "$OUT/combined/DONE"
fi

# 3. fine-tune the main job's detector (its train config, fresh Adam, STEPS steps); a run stopped
#    by the time cap is not exported (rerun to train on)
DET="$OUT/detector/detector.onnx"
if ! done_or "$OUT/detector"; then
  "$BIN/gatevision-train-yolo" --config "$MAIN/$DETM/train_config.json" --init-from "$MAIN/$DETM/best.pt" \
    --steps "$STEPS" --seed "$SEED" --max-minutes "$MAX_MINUTES" --data "$OUT/combined" --eval-data "$OUT/combined" \
    --out "$OUT/detector" --resume --no-progress
  "$BIN/python" -c "import json, sys; s = json.load(open(sys.argv[1])); sys.exit(3 if s['stopped_by_time_limit'] else 0)" \
    "$OUT/detector/summary.json" || { echo "the ${MAX_MINUTES}-min cap stopped the training: rerun to go on" >&2; exit 1; }
  "$BIN/gatevision-export-onnx" --weights "$OUT/detector/best.pt" --out "$DET.tmp.onnx"
  mv "$DET.tmp.onnx" "$DET"
  touch "$OUT/detector/DONE"
fi

# 4. the main job's detector and this one on the three seed-1 splits (redone when the detector is newer)
for det in main far; do
  onnx="$MAIN/$DETM/detector.onnx"; [ $det = far ] && onnx=$DET
  for split in mixed paper far; do
    data="$MAIN/dataset_eval"; [ $split = paper ] && data="$MAIN/dataset_eval_paper"
    [ $split = far ] && data="$OUT/eval_far"
    json="$OUT/det_${det}_on_${split}_seed1.json"; [ $det = far ] && json="$OUT/det_on_${split}_seed1.json"
    [ "$json" -nt "$onnx" ] || "$BIN/gatevision-train-yolo" eval --weights "$onnx" --data "$data" --split test --json "$json"
  done
done

# 5. the servo on the hard start with this detector (50 seeded episodes)
if ! done_or "$OUT/servo_hard" || [ "$DET" -nt "$OUT/servo_hard/DONE" ]; then
  "$BIN/gatevision-nav" eval --policy servo --features bbox --detector "$DET" --start hard --episodes 50 \
    --seed "$EVAL_SEED" --out "$OUT/servo_hard"
  touch "$OUT/servo_hard/DONE"
fi
echo "far mixed detector study done: $OUT"
