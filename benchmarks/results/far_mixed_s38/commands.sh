set -e
cd /work/main
M=/tmp/fresh_s38/runs/main
.venv/bin/gatevision-datagen --config $M/dataset/dataset.json --distance 3 16 --n 3000 --test-n 200 --out runs/far_mixed/dataset --workers 2 --no-progress > /work/logs/far_datagen.log 2>&1
echo datagen_done $(date +%s) >> /work/logs/far_status
.venv/bin/gatevision-train-yolo --preset cpu --init-from $M/detector/best.pt --steps 1000 --data runs/far_mixed/dataset --out runs/far_mixed/detector --seed 0 --no-progress > /work/logs/far_train.log 2>&1
echo train_done $(date +%s) >> /work/logs/far_status
.venv/bin/gatevision-export-onnx --weights runs/far_mixed/detector/best.pt --out runs/far_mixed/detector/detector.onnx > /work/logs/far_export.log 2>&1
.venv/bin/gatevision-nav eval --policy servo --features bbox --detector runs/far_mixed/detector/detector.onnx --start hard --episodes 50 --seed 100000 --out runs/hard_servo_farmixed > /work/logs/hard_farmixed.log 2>&1
echo eval_done $(date +%s) >> /work/logs/far_status
