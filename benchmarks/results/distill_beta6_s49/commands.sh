#!/usr/bin/env bash
# Session 49: a main-job student with a longer beta decay (--beta-rounds 6: betas 1, .8, .6, .4, .2, then 0; the
# default 4 gives 1, .67, .33, 0), everything else the main job's own student_$STUDENT/distill_config.json, on
# session 48's fresh-clone main job (benchmarks/results/main_job_s48; detector md5 004694ba), then the pipeline's
# episodes (unity 100 / hard 50 from seed 100000). Compare with the default's seeds (basic-bb 0-2: 0.977 +- 0.025 /
# 0.893 +- 0.012; first beta-0 round scores 20, 35, 7 of 40) by python3 benchmarks/results/distill_beta6_s49/compare.py.
#   STUDENT=basic-bb SEED=N bash benchmarks/results/distill_beta6_s49/commands.sh   (session 49: N = 2, then 0, then 1)
#   STUDENT=bbox SEED=N bash benchmarks/results/distill_beta6_s49/commands.sh       (session 49: N = 1, then 0)
# One at a time; short unit-test runs shared the cores during basic-bb seeds 2 and 1. (Session 49 ran the bbox seeds
# from a copy of this script with bbox written in; this one is that copy and the basic-bb script merged.)
# Run from the repository, not the run's root: the saved config names the detector relative to the clone
# (runs/main/detector/detector.onnx) and `distill --config` finds it from the config's folder.
# Needs /tmp/fresh_s48/runs/main from benchmarks/results/main_job_s48/commands.sh.
set -euo pipefail
REPO=$(git rev-parse --show-toplevel)
M=${M:-/tmp/fresh_s48/runs/main}
STUDENT=${STUDENT:-basic-bb}
SEED=${SEED:-2}
case $STUDENT in
  basic-bb) NAME=seed$SEED; RUN=br6_s$SEED ;;
  bbox) NAME=bbox_seed$SEED; RUN=bbox_br6_s$SEED ;;
  *) echo "STUDENT must be basic-bb or bbox, got '$STUDENT'" >&2; exit 2 ;;
esac
OUT=${OUT:-/tmp/s49/$RUN}
rm -rf "$OUT" && mkdir -p "$(dirname "$OUT")"
cd "$REPO"
.venv/bin/gatevision-nav distill --config "$M/student_$STUDENT/distill_config.json" --beta-rounds 6 --seed "$SEED" \
  --out "$OUT" --no-progress
for start in unity hard; do n=$([ $start = unity ] && echo 100 || echo 50)
  .venv/bin/gatevision-nav eval --model "$OUT/best_student.zip" --detector "$M/detector/detector.onnx" \
    --start $start --episodes $n --seed 100000 --out "$OUT/eval_$start"
done
# the files kept in benchmarks/results/distill_beta6_s49/$NAME (then: python3 .../compare.py)
D="$REPO/benchmarks/results/distill_beta6_s49/$NAME"
mkdir -p "$D"
cp "$OUT/rounds.json" "$OUT/summary.json" "$OUT/distill_config.json" "$D/"
cp "$OUT/eval_unity/eval_model_${STUDENT}_unity-start.json" "$D/eval_unity.json"
cp "$OUT/eval_hard/eval_model_${STUDENT}_hard-start.json" "$D/eval_hard.json"
(cd "$OUT" && md5sum best_student.zip) > "$D/md5.txt"
