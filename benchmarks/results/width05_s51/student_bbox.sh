#!/usr/bin/env bash
# Session 51, after train.sh: the main job's `bbox` student (its own student_bbox/distill_config.json from session 48's
# run, training seed 0) distilled with the width-0.5 detector in the loop, then the pipeline's episodes (`unity` 100,
# `hard` 50, from seed 100000). M's own student is the width-0.25 row (its eval/bbox_DAgger_student_detector*.json).
set -euo pipefail
M=${M:-/tmp/fresh_s48/runs/main}
X=${X:-/tmp/s51/w05}
R=benchmarks/results/width05_s51
DET=$X/detector/detector.onnx
[ -f "$X/student_bbox/summary.json" ] || .venv/bin/gatevision-nav distill --config "$M/student_bbox/distill_config.json" \
  --detector "$DET" --out "$X/student_bbox" --no-progress
for START in unity hard; do
  N=100; [ $START = hard ] && N=50
  [ -f "$R/bbox_eval_$START.json" ] && continue
  .venv/bin/gatevision-nav eval --model "$X/student_bbox/best_student.zip" --detector "$DET" --start $START \
    --episodes $N --seed 100000 --out "$X/student_bbox/eval_$START" > /dev/null
  python3 -c "import json,sys; d=json.load(open(sys.argv[1])); [e.pop(k, None) for e in d['episodes'] for k in ('path', 'velocity')]; json.dump(d, open(sys.argv[2], 'w'), indent=1)" \
    "$(ls "$X"/student_bbox/eval_$START/eval_*.json)" "$R/bbox_eval_$START.json"
done
cp "$X/student_bbox/rounds.json" "$R/bbox_rounds.json"
python3 - "$R" "$M" <<'PY'
import json, sys
from pathlib import Path
R, M = Path(sys.argv[1]), Path(sys.argv[2])
for name, files in (("width 0.5 (this script)", [R / "bbox_eval_unity.json", R / "bbox_eval_hard.json"]),
                    ("width 0.25 (M's own row)", [M / "eval/bbox_DAgger_student_detector.json",
                                                   M / "eval/bbox_DAgger_student_detector__hard.json"])):
    for f in files:
        d = json.loads(f.read_text())
        s = d["summary"]
        print(name, f.name, s["episodes"], s["success_rate"], round(s["spl"], 2), s.get("timeouts"),
              [e["seed"] for e in d["episodes"] if e["outcome"] != "success"])
PY
