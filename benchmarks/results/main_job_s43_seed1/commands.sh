#!/usr/bin/env bash
# Session 43: a second training seed (1) of the main job's students on session 42's main-job detector
# (runs/main_s42/detector/detector.onnx, md5 2c40c247 = weights/detector_mixed.onnx), each by the pipeline's own
# distillation config (runs/main_s42/student_<F>/distill_config.json) with only --seed changed, then the pipeline's
# rows: 100 `unity` and 50 `hard` episodes from seed 100000 (EVAL_SEED), with and without the escape reflex.
set -euo pipefail
M=${M:-runs/main_s42}
OUT=${OUT:-runs/main_s43_seed1}
SEED=${SEED:-1}
NAV=.venv/bin/gatevision-nav
DET=$M/detector/detector.onnx
for F in ${STUDENTS:-bbox basic-bb}; do
  RUN=$OUT/student_$F
  if [ -f "$RUN/summary.json" ]; then echo "$RUN done"; else
    R=""; [ -f "$RUN/distill_config.json" ] && R=--resume
    $NAV distill --config "$M/student_$F/distill_config.json" --seed "$SEED" --out "$RUN" $R
  fi
  CHOSEN=$(.venv/bin/python -c "from gatevision.nav.distill import chosen_student; print(chosen_student('$RUN'))")
  for START in unity hard; do
    N=100; [ $START = hard ] && N=50
    for ESC in "" "--escape"; do
      NAME=${F}_${START}${ESC:+_escape}
      ls "$OUT/eval/$NAME"/eval_*.json >/dev/null 2>&1 && continue
      $NAV eval --model "$CHOSEN" --detector "$DET" --start $START --episodes $N --seed 100000 $ESC \
        --out "$OUT/eval/$NAME"
    done
  done
done
