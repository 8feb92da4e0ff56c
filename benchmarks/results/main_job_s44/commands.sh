#!/usr/bin/env bash
# Session 44 (issue 9): the main job with framed negatives in its far fine-tune (detector_object_n, default train_n
# since this session), staged on session 42's folder.
#
# The dataset, far data, base detector and teacher stages do not read the new field (check_resume: none of them
# depends on it) and their code did not change (the generator's default images are byte-identical, tested), so they
# come from runs/main_s42 (bash benchmarks/results/main_job_s42/commands.sh). The pipeline then generates
# dataset_object/ (4000 images, seed 5, every 'gate removed' negative framed on another object), trains the far
# fine-tune and the last fine-tune again into detector_far/ and detector/, the students on it, and every evaluation
# row again (eval/ is not copied). STUDENTS=bbox: the bbox student only (session 44 ran this; basic-bb's ~75 min did
# not fit); STUDENTS= (empty) then adds basic-bb, reusing everything else.
set -euo pipefail
M=${M:-runs/main_s42}
OUT=${OUT:-runs/main_s44}
STUDENTS=${STUDENTS-bbox}
mkdir -p "$OUT"
for d in dataset dataset_eval dataset_eval_far dataset_eval_paper dataset_far; do
  [ -e "$OUT/$d" ] || cp -al "$M/$d" "$OUT/"
done
for d in detector_base teacher pipeline_config.json; do [ -e "$OUT/$d" ] || cp -a "$M/$d" "$OUT/"; done
.venv/bin/gatevision-pipeline --out "$OUT" ${STUDENTS:+--students $STUDENTS} --no-progress
md5sum "$OUT/detector/detector.onnx"
python benchmarks/results/main_job_s41/collect.py "$OUT" benchmarks/results/main_job_s44
