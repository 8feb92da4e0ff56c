set -e
# Session 39, at d37498e, CPU alone: the far fine-tune's 8000-image training folder (runs/far_mixed39/combined), trained from scratch
# for the main job's 3000 steps instead of fine-tuned (does the data alone give the gain?). Then, into the same
# ablation folder: --reference runs/main_det_seed1/main_det_seed1.onnx (the seed-1 detector, copied to that name).
cd /work/main
M=/tmp/fresh_s38/runs/main
O=runs/scratch_combined39
[ -f $O/detector/detector.onnx ] || {
  .venv/bin/gatevision-train-yolo --config $M/detector/train_config.json --data runs/far_mixed39/combined \
    --eval-data runs/far_mixed39/combined --seed 0 --out $O/detector --resume --no-progress
  .venv/bin/gatevision-export-onnx --weights $O/detector/best.pt --out $O/detector/detector.onnx; }
for split in mixed paper far farpaper; do
  data=$M/dataset_eval; [ $split = paper ] && data=$M/dataset_eval_paper
  [ $split = far ] && data=runs/far_mixed39/eval_far; [ $split = farpaper ] && data=runs/eval_far_paper_seed1
  [ -f $O/det_on_${split}_seed1.json ] || .venv/bin/gatevision-train-yolo eval --weights $O/detector/detector.onnx \
    --data $data --split test --json $O/det_on_${split}_seed1.json
done
cp $O/detector/detector.onnx $O/scratch_combined39.onnx
.venv/bin/python scripts/sim2real_ablation.py --out runs/ablation_s39_ref --preset cpu --n 4000 --variants \
  --reference $O/scratch_combined39.onnx --seed 0 --test-seed 1
[ -f $O/servo_hard/DONE ] || { .venv/bin/gatevision-nav eval --policy servo --features bbox --detector $O/detector/detector.onnx \
  --start hard --episodes 50 --seed 100000 --out $O/servo_hard && touch $O/servo_hard/DONE; }
echo scratch_done $(date)
