#!/usr/bin/env bash
# Session 54 (staged in session 53, whose run was lost to a machine restart): the main job whole and uninterrupted from a fresh clone at today's defaults (plain `bash run.sh`,
# detector width 0.5 since session 52), timed from the clone with the setup included. Session 52's run of the
# same configuration was stitched from two stops/resumes (benchmarks/results/main_job_w05_s52).
set -euo pipefail
COMMIT=${COMMIT:-04eddb1}
X=${X:-/tmp/fresh_s54}
rm -rf "$X" && git clone -q "$(git rev-parse --show-toplevel)" "$X"
cd "$X" && git checkout -q "$COMMIT"
start=$(date +%s); bash run.sh; echo "wall $(( $(date +%s) - start )) s"
md5sum runs/main/detector_base/detector.onnx runs/main/detector/detector.onnx
