#!/usr/bin/env bash
# Session 45: the robustness suite with the shipped mixed-look detector (weights/detector_mixed.onnx) in the loop.
# Controllers: the servo, the shipped bbox (session 16) and the main job's own students of session 44's staged run
# (needs runs/main_s44 from `bash benchmarks/results/main_job_s44/commands.sh`), all with the escape reflex and the
# star search. 30 episodes per cell from seed 300000; cells are reused on a rerun. Session 45 ran the shipped bbox's
# cells in a second call into another folder and copied them in: the same cells (seeded episodes).
set -euo pipefail
M=${M:-runs/main_s44}
OUT=${OUT:-runs/robust_s45}
mkdir -p "$OUT/ctrl"
ln -sf "$(realpath "$M/student_bbox/best_student.zip")" "$OUT/ctrl/bbox_s44.zip"
ln -sf "$(realpath "$M/student_basic-bb/best_student.zip")" "$OUT/ctrl/basic-bb_s44.zip"
.venv/bin/gatevision-nav eval --suite robust --detector weights/detector_mixed.onnx --out "$OUT" \
    --controllers servo bbox+escape+star "$OUT/ctrl/bbox_s44.zip+escape+star" "$OUT/ctrl/basic-bb_s44.zip+escape+star"
# The main job's bbox student at training seeds 1 and 2 as well (runs/main_s44_seed1, _seed2: main_job_s44 RESULTS):
if [ -f "${M}_seed1/student_bbox/best_student.zip" ] && [ -f "${M}_seed2/student_bbox/best_student.zip" ]; then
  ln -sf "$(realpath "${M}_seed1/student_bbox/best_student.zip")" "$OUT/ctrl/bbox_s44_seed1.zip"
  ln -sf "$(realpath "${M}_seed2/student_bbox/best_student.zip")" "$OUT/ctrl/bbox_s44_seed2.zip"
  .venv/bin/gatevision-nav eval --suite robust --detector weights/detector_mixed.onnx --out "$OUT" \
      --controllers servo bbox+escape+star "$OUT/ctrl/bbox_s44.zip+escape+star" "$OUT/ctrl/bbox_s44_seed1.zip+escape+star" \
      "$OUT/ctrl/bbox_s44_seed2.zip+escape+star" "$OUT/ctrl/basic-bb_s44.zip+escape+star"
fi
C=$OUT/cells
.venv/bin/python scripts/suite_by_water.py "$C/murky__servo.json" "$C/murky__bbox+escape+star.json" \
    "$C/murky__bbox_s44+escape+star.json" "$C/murky__basic-bb_s44+escape+star.json" --json "$OUT/murky_by_water.json"
# The shipped bbox with the plain detector, rerun at this commit (its session-18 cells are from older code):
.venv/bin/gatevision-nav eval --suite robust --controllers bbox+escape+star --detector weights/detector.onnx \
    --out "${OUT}_plain"
# 50 hard starts from seed 100000, with each detector, without and with both reflexes:
for det in detector detector_mixed; do
  for reflex in "" "--escape --star"; do
    .venv/bin/gatevision-nav eval --model bbox --detector "weights/$det.onnx" --start hard --episodes 50 \
        --seed 100000 $reflex --out "runs/shipped_bbox_s45/$det"
  done
done
.venv/bin/gatevision-nav eval --model bbox --detector weights/detector_mixed.onnx --start unity --episodes 100 \
    --seed 100000 --out runs/shipped_bbox_s45/detector_mixed
.venv/bin/python benchmarks/results/robust_s45/detector_pairs.py
