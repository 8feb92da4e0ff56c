#!/usr/bin/env bash
# Session 49: the main job's basic-bb student with a longer beta decay (--beta-rounds 6: betas 1, .8, .6, .4, .2,
# then 0; the default 4 gives 1, .67, .33, 0), everything else the main job's own distill_config.json, on session
# 48's fresh-clone main job (benchmarks/results/main_job_s48; detector md5 004694ba). Compare with the default's
# seeds 0-2 (README: 0.977 +- 0.025 / 0.893 +- 0.012; first beta-0 round scores 20, 35, 7 of 40).
# Run from the repository, not the run's root: the saved config names the detector relative to the clone
# (runs/main/detector/detector.onnx) and `distill --config` finds it from the config's folder.
# Needs /tmp/fresh_s48/runs/main from benchmarks/results/main_job_s48/commands.sh. Seeds 0, 1, 2: SEED=0 bash ...;
# session 49 ran seed 2, then 0, then 1, one at a time (short unit-test runs alongside seeds 2 and 1); then python3 benchmarks/results/distill_beta6_s49/compare.py.
set -euo pipefail
REPO=$(git rev-parse --show-toplevel)
M=${M:-/tmp/fresh_s48/runs/main}
SEED=${SEED:-2}
OUT=${OUT:-/tmp/s49/br6_s$SEED}
rm -rf "$OUT" && mkdir -p "$(dirname "$OUT")"
cd "$REPO"
.venv/bin/gatevision-nav distill --config "$M/student_basic-bb/distill_config.json" --beta-rounds 6 --seed "$SEED" \
  --out "$OUT" --no-progress
for start in unity hard; do n=$([ $start = unity ] && echo 100 || echo 50)
  .venv/bin/gatevision-nav eval --model "$OUT/best_student.zip" --detector "$M/detector/detector.onnx" \
    --start $start --episodes $n --seed 100000 --out "$OUT/eval_$start"
done
# the files kept in benchmarks/results/distill_beta6_s49/seed$SEED (then: python3 .../compare.py)
D="$REPO/benchmarks/results/distill_beta6_s49/seed$SEED"
mkdir -p "$D"
cp "$OUT/rounds.json" "$OUT/summary.json" "$OUT/distill_config.json" "$D/"
cp "$OUT/eval_unity/eval_model_basic-bb_unity-start.json" "$D/eval_unity.json"
cp "$OUT/eval_hard/eval_model_basic-bb_hard-start.json" "$D/eval_hard.json"
(cd "$OUT" && md5sum best_student.zip) > "$D/md5.txt"
