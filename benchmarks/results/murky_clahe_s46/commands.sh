#!/usr/bin/env bash
# Session 46: contrast enhancement (CLAHE on the L channel, clip 3, 4x4 tiles) in front of the mixed detector, a
# negative result for the murky cell. Run from the repository root after `bash scripts/setup.sh`.
set -euo pipefail
D=benchmarks/results/murky_clahe_s46
.venv/bin/python $D/static_frames.py                      # the table in static_frames.txt; picture /tmp/s46/vis2.png
# the shipped bbox + escape + star through the suite's murky and nominal cells with CLAHE in front of the detector
.venv/bin/python $D/suite_clahe.py bbox+escape+star runs/murky_clahe_s46 3.0 4 murky,nominal
.venv/bin/python scripts/suite_by_water.py runs/murky_clahe_s46/cells/murky__bbox+escape+star.json
