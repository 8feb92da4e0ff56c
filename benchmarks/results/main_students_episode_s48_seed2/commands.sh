#!/usr/bin/env bash
# Session 48: a third training seed (2) of the main job's basic-bb student at today's default (episode
# weighting), on session 48's fresh-clone main job (benchmarks/results/main_job_s48; its detector is md5
# 004694ba, the same file as session 46's, so seeds 0 and 1 of session 47 were on this detector too).
# Needs /tmp/fresh_s48/runs/main from benchmarks/results/main_job_s48/commands.sh.
set -euo pipefail
REPO=$(git rev-parse --show-toplevel)
M=${M:-/tmp/fresh_s48/runs/main}
OUT=${OUT:-/tmp/s48/bb_s2}
rm -rf "$OUT" && mkdir -p "$(dirname "$OUT")"
cd "$M/../.."   # the config names the detector relative to the clone (runs/main/detector/detector.onnx)
"$REPO/.venv/bin/gatevision-nav" distill --config "$M/student_basic-bb/distill_config.json" --seed 2 --out "$OUT" --no-progress
for start in unity hard; do n=$([ $start = unity ] && echo 100 || echo 50)
  "$REPO/.venv/bin/gatevision-nav" eval --model "$OUT/best_student.zip" --detector "$M/detector/detector.onnx" \
    --start $start --episodes $n --seed 100000 --out "$OUT/eval_$start"
done
