#!/usr/bin/env bash
# Session 50: the main job with 4000 paper-look far images in its far fine-tune (detector_far_paper_n), staged on
# session 48's fresh-clone run (bash benchmarks/results/main_job_s48/commands.sh, M): its dataset, far data, framed
# negatives, base detector and teacher (none of them reads the new field; check_resume agrees), then the pipeline
# generates dataset_far_paper/ (seed 7), trains the far and the last fine-tunes again, both students and every
# evaluation row (eval/ is not copied).
set -euo pipefail
M=${M:-/tmp/fresh_s48/runs/main}
OUT=${OUT:-/tmp/s50/main_fp}
N=${N:-4000}
mkdir -p "$OUT"
for d in dataset dataset_eval dataset_eval_far dataset_eval_paper dataset_far dataset_object; do
  [ -e "$OUT/$d" ] || cp -al "$M/$d" "$OUT/"
done
for d in detector_base teacher pipeline_config.json; do [ -e "$OUT/$d" ] || cp -a "$M/$d" "$OUT/"; done
.venv/bin/gatevision-pipeline --out "$OUT" --detector-far-paper-n "$N" --no-progress
md5sum "$OUT/detector/detector.onnx"
