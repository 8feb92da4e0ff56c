#!/usr/bin/env bash
# The hard start's false peaks, detector side (issue 8). Session 22 traced the shipped students'
# remaining `hard` timeouts to starts whose first turn peaks on a false box (far empty water, a
# pale prop) above a gate 11-15 m away. This fine-tunes the shipped detector on the env's own
# frames at such poses (scripts/env_frames.py: start turns and approach views of training seeds
# 400000+, hard and unity starts) mixed with the generator's 3-16 m data it was fine-tuned on
# before, then scores shipped and new detectors on the seed-1 splits (3-9 m, 3-16 m) and the env
# frames' test split, measures the turn's peak on the tuning seeds (scripts/turn_cue.py, 200000),
# and runs the shipped students with each detector on `hard` (50 from 100000) and `unity` (100).
#
#   bash scripts/env_frames_detector.sh            (31 min on 2 slow cores in session 24; resumable: rerun it)
#   OUT=runs/s24 STEPS=1500 SEED=0 bash scripts/env_frames_detector.sh
#   OUT=runs/s25 MIN_VIS=1.2 SELECT=ap_50 bash scripts/env_frames_detector.sh   (session 25: faint gates
#     dropped from the env frames, best.pt by AP@0.5, which counts the false boxes on negatives)
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
PY=${PY:-.venv/bin/python}
OUT=${OUT:-runs/env_frames}
STEPS=${STEPS:-1500}
SEED=${SEED:-0}
MIN_VIS=${MIN_VIS:-0}      # env frames: drop positives below this signal / clutter ratio (0: off, session 24)
SELECT=${SELECT:-mean_iou} # the fine-tune's best.pt metric (mean_iou: session 24)
EVAL_SEED=${EVAL_SEED:-100000}
STUDENTS=${STUDENTS:-"bbox basic-bb"}
mkdir -p "$OUT"
done_or() { [ -f "$1/DONE" ]; }

# 1. data: env frames (train seeds 400000+, test 410000+); the generator's 3-16 m set (seed 0) and
#    the seed-1 test splits at 3-16 m and 3-9 m
done_or "$OUT/env_frames" || { rm -rf "$OUT/env_frames"; "$PY" scripts/env_frames.py --out "$OUT/env_frames" \
  --episodes 200 --seed 400000 --test-episodes 30 --test-seed 410000 --min-visibility "$MIN_VIS"; touch "$OUT/env_frames/DONE"; }
done_or "$OUT/far_data" || { "$BIN/gatevision-datagen" --n 4000 --test-n 400 --seed 0 --distance 3 16 \
  --workers 2 --out "$OUT/far_data" --no-progress; touch "$OUT/far_data/DONE"; }
done_or "$OUT/eval_far" || { "$BIN/gatevision-datagen" --n 1 --test-n 400 --seed 1 --distance 3 16 \
  --workers 2 --out "$OUT/eval_far" --no-progress; touch "$OUT/eval_far/DONE"; }
done_or "$OUT/eval_near" || { "$BIN/gatevision-datagen" --n 1 --test-n 400 --seed 1 \
  --workers 2 --out "$OUT/eval_near" --no-progress; touch "$OUT/eval_near/DONE"; }

# 2. the mix: links to both sets' images and labels (train and test), one YOLO folder
done_or "$OUT/mix" || { rm -rf "$OUT/mix"; "$PY" - "$OUT" <<'EOF'
import json, os, sys
from pathlib import Path
out = Path(sys.argv[1])
mix = out / "mix"
for split in ("train", "test"):
    for kind in ("images", "labels"):
        (mix / kind / split).mkdir(parents=True, exist_ok=True)
    for tag, src in (("e", out / "env_frames"), ("g", out / "far_data")):
        if split == "test" and tag == "e":
            continue  # the env frames' test split is held out for step 4: the checkpoint is chosen on far_data's
        for img in sorted((src / "images" / split).iterdir()):
            os.symlink(img.resolve(), mix / "images" / split / f"{tag}{img.name}")
            lab = src / "labels" / split / f"{img.stem}.txt"
            os.symlink(lab.resolve(), mix / "labels" / split / f"{tag}{img.stem}.txt")
(mix / "data.yaml").write_text("path: .\ntrain: images/train\nval: images/test\nnames: ['gate']\n")
(mix / "dataset.json").write_text(json.dumps({"camera": "square", "source": "env_frames + far_data links"}) + "\n")
EOF
touch "$OUT/mix/DONE"; }

# 3. fine-tune the shipped detector on the mix (cpu preset, fresh Adam), best by mean IoU on the mix's test
#    split (far_data's test images only), or by $SELECT
[ -f "$OUT/detector/detector.onnx" ] || {
  "$BIN/gatevision-train-yolo" --preset cpu --init-from weights/detector.pt --steps "$STEPS" --seed "$SEED" \
    --data "$OUT/mix" --buffer-size 6000 --select "$SELECT" --out "$OUT/detector" --resume --no-progress
  "$BIN/gatevision-export-onnx" --weights "$OUT/detector/best.pt" --out "$OUT/detector/detector.onnx"; }
DET="$OUT/detector/detector.onnx"

# 4. both detectors on the three test splits, and the start turn's peak on the tuning seeds
for det in shipped new; do
  onnx=weights/detector.onnx; [ $det = new ] && onnx=$DET
  for split in near far env; do
    data="$OUT/eval_$split"; [ $split = env ] && data="$OUT/env_frames"
    [ -f "$OUT/det_${det}_on_${split}.json" ] || "$BIN/gatevision-train-yolo" eval --weights "$onnx" \
      --data "$data" --split test --json "$OUT/det_${det}_on_${split}.json"
  done
  [ -f "$OUT/turn_${det}_hard_200000.json" ] || "$PY" scripts/turn_cue.py --detector "$onnx" --episodes 50 \
    --seed 200000 --out "$OUT/turn_${det}_hard_200000.json"
done

# 5. the shipped students with the new detector (the shipped detector's rows: docs/RESULTS.md, same seeds)
ev() {  # name start episodes args...
  local name=$1 start=$2 n=$3; shift 3
  done_or "$OUT/$name" || { "$BIN/gatevision-nav" eval "$@" --detector "$DET" --start "$start" --episodes "$n" \
    --seed "$EVAL_SEED" --out "$OUT/$name"; touch "$OUT/$name/DONE"; }
}
for f in $STUDENTS; do
  ev "${f}_hard" hard 50 --model "$f"
done
for f in $STUDENTS; do
  ev "${f}_unity" unity 100 --model "$f"
done
echo "env_frames_detector: done ($OUT)"
