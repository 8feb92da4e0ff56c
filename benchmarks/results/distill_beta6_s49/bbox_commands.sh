#!/usr/bin/env bash
# Session 49: the main job's bbox student with --beta-rounds 6 at training seed 1 (the default's seed 1 dipped to
# 8 of 40 at its first beta-0 round: benchmarks/results/main_students_episode_s47/bbox_s1), everything else the main
# job's own student_bbox/distill_config.json, on session 48's fresh-clone main job (detector md5 004694ba), then the
# pipeline's episodes. Seeds run: 1, then 0 (SEED=0). Needs /tmp/fresh_s48/runs/main from benchmarks/results/main_job_s48/commands.sh.
set -euo pipefail
REPO=$(git rev-parse --show-toplevel)
M=${M:-/tmp/fresh_s48/runs/main}
SEED=${SEED:-1}
OUT=${OUT:-/tmp/s49/bbox_br6_s$SEED}
rm -rf "$OUT" && mkdir -p "$(dirname "$OUT")"
cd "$REPO"
.venv/bin/gatevision-nav distill --config "$M/student_bbox/distill_config.json" --beta-rounds 6 --seed "$SEED" \
  --out "$OUT" --no-progress
for start in unity hard; do n=$([ $start = unity ] && echo 100 || echo 50)
  .venv/bin/gatevision-nav eval --model "$OUT/best_student.zip" --detector "$M/detector/detector.onnx" \
    --start $start --episodes $n --seed 100000 --out "$OUT/eval_$start"
done
D="$REPO/benchmarks/results/distill_beta6_s49/bbox_seed$SEED"
mkdir -p "$D"
cp "$OUT/rounds.json" "$OUT/summary.json" "$OUT/distill_config.json" "$D/"
cp "$OUT/eval_unity/eval_model_bbox_unity-start.json" "$D/eval_unity.json"
cp "$OUT/eval_hard/eval_model_bbox_hard-start.json" "$D/eval_hard.json"
(cd "$OUT" && md5sum best_student.zip) > "$D/md5.txt"
