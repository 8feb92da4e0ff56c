# Session 39, at 2db23c8 (the script) on this machine's 2 cores, one job at a time.
# M: session 38's fresh-clone main job (bash run.sh at fa800cd), /tmp/fresh_s38/runs/main.
set -e
MAIN=/tmp/fresh_s38/runs/main OUT=runs/far_mixed39 bash scripts/far_mixed_detector.sh   # 33 min
python scripts/sim2real_ablation.py --out runs/ablation_s39_ref --preset cpu --n 4000 --variants \
  --reference weights/detector.onnx weights/detector_mixed.onnx runs/far_mixed/detector/detector.onnx \
  runs/far_mixed39/detector/detector.onnx --seed 0 --test-seed 1
  # (weights/detector_mixed.onnx was session 38's, runs/far_mixed is session 38's short fine-tune)
gatevision-datagen --n 1 --test-n 400 --seed 1 --distance 3 16 --workers 2 --out runs/eval_far_paper_seed1
for w in weights/detector.onnx weights/detector_mixed.onnx runs/far_mixed/detector/detector.onnx runs/far_mixed39/detector/detector.onnx; do
  gatevision-train-yolo eval --weights $w --data runs/eval_far_paper_seed1 --split test --json far_paper_split/$(echo $w | tr / _).json
done
# (far_paper_split/weights_detector_mixed.onnx.json was renamed s38_detector_mixed.onnx.json: that file was then
#  session 38's detector_mixed.onnx, replaced by the ship below)
python scripts/ship_weights.py --update --mixed-detector \
  runs/far_mixed39/detector=runs/far_mixed39/det_on_mixed_seed1.json=runs/far_mixed39/det_on_paper_seed1.json
