#!/usr/bin/env bash
# Session 40: the main job's students on 50 `hard` starts (gate 5-15 m away, out of view), each with
# its own run's detector: session 40's main job (far fine-tune) against session 38's (3-9 m detector).
# S40 / S38: the two fresh-clone run folders (`bash run.sh` at f08dde6 and at fa800cd).
set -euo pipefail
S40=${S40:-/tmp/fresh_s40/runs/main}
S38=${S38:-/tmp/fresh_s38/runs/main}
OUT=${OUT:-runs/hard_students_s40}
for tag in s40 s38; do
  run=$S40; [ $tag = s38 ] && run=$S38
  for f in bbox basic-bb; do
    [ -f "$OUT/${tag}_$f/DONE" ] && continue
    .venv/bin/gatevision-nav eval --model "$run/student_$f/best_student.zip" --detector "$run/detector/detector.onnx" \
      --start hard --episodes 50 --seed 100000 --out "$OUT/${tag}_$f"
    touch "$OUT/${tag}_$f/DONE"
  done
done
