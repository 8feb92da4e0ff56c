#!/usr/bin/env bash
# Session 41 (issue 11): the main job's students distilled by the shipped bbox controller's recipe
# (servo-gated teacher, sweep search, unity + hard-start mix with detector faults, 96-decision BPTT,
# up to 8 rounds) and every detector-box controller evaluated on the hard start too (eval_starts).
#
# The stages before the students (dataset, far data, detector base, detector, teacher) do not read
# the new fields and their code did not change, so they were taken from session 40's fresh-clone run
# folder (bash run.sh at f08dde6, seed 0; its detector is md5-identical to weights/detector_mixed.onnx,
# its teacher rows are session 38's to the digit) and the pipeline was resumed on them with the code of 0af05ee
# (this session's first commits; the later ones change docs, the report's words and the model card).
# A fresh `bash run.sh` at this commit computes the same files on this machine (runs here are
# bit-reproducible across sessions), in about 100 min + the new students and rows; not run whole here.
set -euo pipefail
S40=${S40:?a run folder of bash run.sh at f08dde6 (or later), e.g. /tmp/fresh_s40/runs/main}
OUT=${OUT:-runs/main_s41}
mkdir -p "$OUT"
(cd "$S40" && cp -a dataset dataset_combined dataset_eval dataset_eval_far dataset_eval_paper dataset_far \
   dataset_preview.png detector detector_base detector_*.png eval pipeline_config.json teacher "$OLDPWD/$OUT/")
md5sum "$OUT/detector/detector.onnx" weights/detector_mixed.onnx
# the saved config is session 40's; today's defaults differ only in the students' and rows' fields,
# which no stage already in the folder reads, so the resume check lets them through
.venv/bin/gatevision-pipeline --out "$OUT" --no-progress
# then the `paper-text` column (the unity place with the gate out of view): only its 5 rows are run,
# everything else is reused (6.5 min); the saved pipeline_config.json here is this second call's
.venv/bin/gatevision-pipeline --out "$OUT" --eval-starts hard paper-text --no-progress
python benchmarks/results/main_job_s41/collect.py "$OUT"
