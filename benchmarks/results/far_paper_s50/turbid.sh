#!/usr/bin/env bash
# Session 50, after main_job.sh and commands.sh: the far fine-tune's added images aimed at the `hard` failures
# alone: 4000 paper-look images in the most turbid water type (williamson2022:II) with the gate 10-16 m away (seed 8),
# in place of main_job.sh's 4000 paper-look ones at 3-16 m in all four types. The far and last fine-tunes by hand
# with the main job's own configs (M's train_config.json files, M's base detector, the same selection split), then
# the servo on the pipeline's 50 `hard` episodes and the detector on the splits of commands.sh.
set -euo pipefail
M=${M:-/tmp/fresh_s48/runs/main}
X=${X:-/tmp/s50/turbid}
S=${S:-/tmp/s50/splits}
R=benchmarks/results/far_paper_s50
G=.venv/bin/gatevision-datagen
Y=.venv/bin/gatevision-train-yolo
mkdir -p "$X"
[ -f "$X/dataset_turbid/dataset.json" ] || $G --config "$M/dataset_far/dataset.json" --look paper --seed 8 --n 4000 \
  --test-n 0 --distance 10 16 --water-types williamson2022:II --workers 2 --out "$X/dataset_turbid" --no-progress
.venv/bin/python - "$M" "$X" <<'PY'
import sys
from pathlib import Path
from gatevision.pipeline import combine_datasets
M, X = Path(sys.argv[1]), Path(sys.argv[2])
if not (X / "dataset_combined").exists():
    print(combine_datasets(X / "dataset_combined", train=[("near", M / "dataset"), ("far", M / "dataset_far"),
                                                          ("obj", M / "dataset_object"), ("turbid", X / "dataset_turbid")],
                           test=[("far", M / "dataset_far")]))
PY
[ -f "$X/detector_far/summary.json" ] || $Y --config "$M/detector_far/train_config.json" --data "$X/dataset_combined" \
  --eval-data "$X/dataset_combined" --init-from "$M/detector_base/best.pt" --out "$X/detector_far" --no-progress
[ -f "$X/detector/summary.json" ] || $Y --config "$M/detector/train_config.json" --data "$X/dataset_combined" \
  --eval-data "$X/dataset_combined" --init-from "$X/detector_far/best.pt" --out "$X/detector" --no-progress
[ -f "$X/detector/detector.onnx" ] || .venv/bin/gatevision-export-onnx --weights "$X/detector/best.pt" \
  --out "$X/detector/detector.onnx" > /dev/null
DET=$X/detector/detector.onnx
md5sum "$DET" | tee "$R/md5_turbid.txt"
[ -f "$R/servo_hard_turbid.json" ] || { .venv/bin/gatevision-nav eval --policy servo --features bbox --detector "$DET" \
  --start hard --episodes 50 --seed 100000 --out "$X/servo_hard" > /dev/null &&
  cp "$X"/servo_hard/eval_*.json "$R/servo_hard_turbid.json"; }
for SP in dataset_eval_paper dataset_eval dataset_eval_far; do
  $Y eval --weights "$DET" --data "$M/$SP" --json "$R/turbid__$SP.json" > /dev/null
done
$Y eval --weights "$DET" --data "$S/eval_far_paper" --json "$R/turbid__eval_far_paper.json" > /dev/null
$Y eval --weights "$DET" --data "$S/abl/test_all_on" --json "$R/turbid__randomized.json" > /dev/null
$Y eval --weights "$DET" --data "$S/eval_obj_framed" --json "$R/turbid__framed.json" > /dev/null
python3 "$R/table.py"
