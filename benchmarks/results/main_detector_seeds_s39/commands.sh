# The main job's detector (mixed look, cpu preset, 3000 steps) at training seeds 1 and 2 on the
# main job's own dataset (seed 0), to put a spread on its seed-0 figures (session 38's fresh clone).
# M: that main job's folder (bash run.sh at fa800cd); run from the repository root.
set -e
M=${M:-/tmp/fresh_s38/runs/main}
for S in ${SEEDS:-1}; do  # session 39 ran seed 1 only (seed 2 was stopped for another run)
  O=runs/main_det_seed$S
  [ -f $O/detector.onnx ] || {
    .venv/bin/gatevision-train-yolo --config $M/detector/train_config.json --data $M/dataset --eval-data $M/dataset \
      --seed $S --out $O --resume --no-progress
    .venv/bin/gatevision-export-onnx --weights $O/best.pt --out $O/detector.onnx; }
  for split in eval eval_paper; do
    [ -f $O/on_${split}_seed1.json ] || .venv/bin/gatevision-train-yolo eval --weights $O/detector.onnx \
      --data $M/dataset_$split --split test --json $O/on_${split}_seed1.json
  done
done
