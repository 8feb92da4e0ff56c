#!/usr/bin/env bash
# Session 42 (issue 9): the main job with the detector's last fine-tune at the paper's learning rate
# (detector_polish_steps 500, detector_polish_lr 1e-4, the defaults since 4787e3c), staged on session 41's folder.
#
# The dataset, base detector, far fine-tune and teacher stages do not read the new fields and their code did not
# change, so they come from runs/main_s41 (session 40's fresh-clone stages, bash run.sh at f08dde6, seed 0), the far
# fine-tune moved from detector/ to detector_far/ where the new chain keeps it. The pipeline then trains the last
# fine-tune into detector/ (md5-identical to benchmarks/results/polish_s42's seed-0 detector, 2c40c247), the
# students on it, and every evaluation row again (eval/ is not copied). Code of 4787e3c-019eece for the stages that ran.
set -euo pipefail
M=${M:-runs/main_s41}
OUT=${OUT:-runs/main_s42}
mkdir -p "$OUT"
for d in dataset dataset_combined dataset_eval dataset_eval_far dataset_eval_paper dataset_far; do cp -al "$M/$d" "$OUT/"; done
cp -r "$M/detector_base" "$M/teacher" "$M/pipeline_config.json" "$M/dataset_preview.png" "$OUT/"
cp -r "$M/detector" "$OUT/detector_far"
# first the bbox student and every row it has (the saved config lacks the new fields: the resume check reads them as
# 0, the behaviour of before, and lets them through since no folder that depends on them is there yet)
.venv/bin/gatevision-pipeline --out "$OUT" --students bbox
# then basic-bb (the design card's students): the bbox student and rows are reused
.venv/bin/gatevision-pipeline --out "$OUT"
md5sum "$OUT/detector/detector.onnx" weights/detector_mixed.onnx
python benchmarks/results/main_job_s41/collect.py "$OUT" benchmarks/results/main_job_s42
