#!/usr/bin/env bash
# Session 51, after train.sh: the width-0.5 detector (W), session 48's main-job detector (width 0.25, M) and the
# shipped paper-look detector on the session-50 splits (benchmarks/results/far_paper_s50/commands.sh makes them in S)
# plus 400 framed negatives (seed 1, 1600 images with every negative framed on another object; its first 400 are
# S's eval_obj), each at its own saved threshold; then the servo on the pipeline's 50 `hard` episodes with W (M's row
# is its own run's eval/servo_detector_box__hard.json, the shipped one far_paper_s50's). The second training seed
# (SEED=1 X=/tmp/s51/w05_s1 bash .../train.sh; X1 here) is scored the same way once it is there (tag w05s1).
set -euo pipefail
M=${M:-/tmp/fresh_s48/runs/main}
X=${X:-/tmp/s51/w05}
X1=${X1:-/tmp/s51/w05_s1}
S=${S:-/tmp/s50/splits}
F=${F:-/tmp/s51/eval_obj1600}
R=benchmarks/results/width05_s51
G=.venv/bin/gatevision-datagen
Y=.venv/bin/gatevision-train-yolo
[ -f "$F/dataset.json" ] || $G --config "$M/dataset_eval/dataset.json" --object-negatives 1.0 --n 1 --test-n 1600 \
  --workers 2 --out "$F" --no-progress
.venv/bin/python - "$F" <<'PY'
import json, os, sys
from pathlib import Path
src = Path(sys.argv[1])
dst = src.with_name(src.name + "_framed")  # its framed negatives alone
if not dst.exists():
    for d in ("images/test", "labels/test"):
        (dst / d).mkdir(parents=True)
    for line in open(src / "manifest.jsonl"):
        r = json.loads(line)
        if r["kind"] == "negative_object":
            stem = f"{r['index']:06d}"
            img = next((src / "images/test").glob(stem + ".*"))
            os.link(img, dst / "images/test" / img.name)
            os.link(src / "labels/test" / f"{stem}.txt", dst / "labels/test" / f"{stem}.txt")
    (dst / "data.yaml").write_text("train: images/test\nval: images/test\nnc: 1\nnames: ['gate']\n")
PY
TAGS="w05 main shipped"; [ -f "$X1/detector/detector.onnx" ] && TAGS="w05 w05s1 main shipped"
md5sum "$M/detector/detector.onnx" "$X/detector/detector.onnx" $([ -f "$X1/detector/detector.onnx" ] && echo "$X1/detector/detector.onnx") \
  weights/detector.onnx | tee "$R/md5.txt"
for TAG in $TAGS; do
  DET=$M/detector/detector.onnx; [ $TAG = w05 ] && DET=$X/detector/detector.onnx
  [ $TAG = w05s1 ] && DET=$X1/detector/detector.onnx
  [ $TAG = shipped ] && DET=weights/detector.onnx
  for S_ in dataset_eval_paper dataset_eval dataset_eval_far; do
    [ -f "$R/${TAG}__$S_.json" ] || $Y eval --weights "$DET" --data "$M/$S_" --json "$R/${TAG}__$S_.json" > /dev/null
  done
  for S_ in eval_far_paper:eval_far_paper abl/test_all_on:randomized eval_obj_framed:framed; do
    [ -f "$R/${TAG}__${S_#*:}.json" ] || $Y eval --weights "$DET" --data "$S/${S_%%:*}" --json "$R/${TAG}__${S_#*:}.json" > /dev/null
  done
  [ -f "$R/${TAG}__framed400.json" ] || $Y eval --weights "$DET" --data "${F}_framed" --json "$R/${TAG}__framed400.json" > /dev/null
  [ -f "$R/${TAG}__obj1600.json" ] || $Y eval --weights "$DET" --data "$F" --json "$R/${TAG}__obj1600.json" > /dev/null
done
strip() { python3 -c "import json,sys; d=json.load(open(sys.argv[1])); d.pop('key', None); [e.pop(k, None) for e in d['episodes'] for k in ('path', 'velocity')]; json.dump(d, open(sys.argv[2], 'w'), indent=1)" "$1" "$2"; }
[ -f "$R/servo_hard_main.json" ] || strip "$M/eval/servo_detector_box__hard.json" "$R/servo_hard_main.json"
[ -f "$R/servo_hard_shipped.json" ] || cp benchmarks/results/far_paper_s50/servo_hard_shipped.json "$R/"
[ -f "$R/servo_hard_w05.json" ] || { .venv/bin/gatevision-nav eval --policy servo --features bbox \
  --detector "$X/detector/detector.onnx" --start hard --episodes 50 --seed 100000 --out "$X/servo_hard" > /dev/null &&
  strip "$(ls "$X"/servo_hard/eval_*.json)" "$R/servo_hard_w05.json"; }
[ ! -f "$X1/detector/detector.onnx" ] || [ -f "$R/servo_hard_w05s1.json" ] || { .venv/bin/gatevision-nav eval --policy servo \
  --features bbox --detector "$X1/detector/detector.onnx" --start hard --episodes 50 --seed 100000 --out "$X1/servo_hard" \
  > /dev/null && strip "$(ls "$X1"/servo_hard/eval_*.json)" "$R/servo_hard_w05s1.json"; }
python3 "$R/table.py"
[ -f "$R/tradeoff.json" ] || .venv/bin/python "$R/tradeoff.py" "$M/detector/detector.onnx" "$X/detector/detector.onnx" \
  $([ -f "$X1/detector/detector.onnx" ] && echo "$X1/detector/detector.onnx") --run "$M" --framed "${F}_framed" \
  --json "$R/tradeoff.json" > "$R/tradeoff.txt"
