#!/usr/bin/env bash
# Session 47: the main job's students stage and evaluation again with --distill-loss-weighting episode,
# on session 46's fresh-clone run (benchmarks/results/main_job_s46: its data, detector 004694ba and
# teacher are reused, hard-linked; its students are not copied). Needs /tmp/fresh_s46/runs/main from
# benchmarks/results/main_job_s46/commands.sh. The pipeline is this checkout's (session 47).
set -euo pipefail
REPO=$(git rev-parse --show-toplevel)
SRC=${SRC:-/tmp/fresh_s46/runs/main}
rm -rf /tmp/s47/ew0 && mkdir -p /tmp/s47/ew0/runs/main && cd "$SRC"
for f in *; do case $f in student_*|eval|pipeline_config.json|report.md) ;; *) cp -al "$f" /tmp/s47/ew0/runs/main/ ;; esac; done
cp pipeline_config.json report.md /tmp/s47/ew0/runs/main/ && cp -r eval /tmp/s47/ew0/runs/main/
cd /tmp/s47/ew0
# seed 0: the pipeline's own students stage (the 'episode' default since session 47) and its evaluation
"$REPO/.venv/bin/gatevision-pipeline" --out runs/main --distill-loss-weighting episode --no-progress
# seed 1: the same DistillConfig with another training seed, then the pipeline's rows for it
"$REPO/.venv/bin/gatevision-nav" distill --config runs/main/student_basic-bb/distill_config.json --seed 1 --out runs/bb_s1 --no-progress
"$REPO/.venv/bin/gatevision-nav" distill --config runs/main/student_bbox/distill_config.json --seed 1 --out runs/bbox_s1 --no-progress
# the pair: basic-bb at seed 1 with the old default
"$REPO/.venv/bin/gatevision-nav" distill --config runs/main/student_basic-bb/distill_config.json --seed 1 --loss-weighting chunk --out runs/bb_chunk_s1 --no-progress
for f in bb_s1 bbox_s1 bb_chunk_s1; do for start in unity hard; do n=$([ $start = unity ] && echo 100 || echo 50)
  "$REPO/.venv/bin/gatevision-nav" eval --model runs/$f/best_student.zip --detector runs/main/detector/detector.onnx \
    --start $start --episodes $n --seed 100000 --out runs/$f/eval_$start
done; done
# check: the CLI's rows are the pipeline's (seed 0's basic-bb on hard 50: the same episodes)
"$REPO/.venv/bin/gatevision-nav" eval --model runs/main/student_basic-bb/best_student.zip --detector runs/main/detector/detector.onnx \
  --start hard --episodes 50 --seed 100000 --out runs/verify_hard
