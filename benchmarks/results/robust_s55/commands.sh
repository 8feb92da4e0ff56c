#!/usr/bin/env bash
# Session 55: the robustness suite with the shipped pair of session 52 (weights/detector_mixed.onnx, width 0.5, and
# weights/controller_bbox-mixed.zip, the main job's bbox student distilled with it in the loop), beside the servo and
# the shipped session-16 bbox on the same detector, all learned ones with the escape reflex and the star search.
# 30 episodes per cell from seed 300000 (the suite's default, as session 45); cells are reused on a rerun.
set -euo pipefail
OUT=${OUT:-runs/robust_s55}
.venv/bin/gatevision-nav eval --suite robust --detector weights/detector_mixed.onnx --out "$OUT" \
    --controllers servo bbox+escape+star weights/controller_bbox-mixed.zip+escape+star
C=$OUT/cells
.venv/bin/python scripts/suite_by_water.py "$C/murky__servo.json" "$C/murky__bbox+escape+star.json" \
    "$C/murky__controller_bbox-mixed+escape+star.json" --json "$OUT/murky_by_water.json"
