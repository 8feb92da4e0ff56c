#!/usr/bin/env bash
# Session 53, after benchmarks/results/main_job_s54/commands.sh (its run folder M): the main job's detector with
# its saved threshold re-chosen under --detector-max-fpr caps (the pipeline's own calibration split and function,
# on a copy: nothing retrains), scored on the run's seed-1 splits and 400 framed negatives of seed 1.
set -euo pipefail
M=${M:-/tmp/fresh_s54/runs/main}
W=${W:-/tmp/s54/cal}
.venv/bin/python benchmarks/results/calibration_s53/measure.py --run "$M" --work "$W" --out benchmarks/results/calibration_s53
