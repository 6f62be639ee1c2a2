#!/bin/bash
# The training of the shipped models/skyeye_lite.onnx (2026-12-17), as run: no BEV ground truth anywhere.
# Data: bash benchmarks/make_synthetic_splits.sh /work/data; then geometric pseudolabels of train and val:
#   skyeye pseudolabel /work/data/ex/train --depth geometric --workers 2
#   skyeye pseudolabel /work/data/ex/val --depth geometric --workers 2
# The explicit 1e-3 phase was stopped by hand after its step-1800 checkpoint (the val curve had flattened) and the
# 2e-4 phase after step 1030 (no gain since step 600); best.pt of the last phase was finalised and exported.
set -euo pipefail
cd "$(dirname "$0")/.."
S=${SKYEYE:-.venv/bin/skyeye}
R=${RUNS:-/work/runs}
$S train /work/data/ex/train --stage implicit --out $R/implicit --steps 300 --num-threads 2 \
   --val /work/data/ex/val --val-every 100 --no-progress
$S train /work/data/ex/train --stage explicit --labels pseudo --init $R/implicit/last.pt --out $R/skyeye \
   --steps 6000 --stop-at-step 1800 --num-threads 2 --val /work/data/ex/val --val-every 200 --no-progress
$S train /work/data/ex/train --stage explicit --labels pseudo --init $R/skyeye/step_001800.pt --out $R/skyeye_lowlr \
   --steps 1300 --stop-at-step 1030 --lr-explicit 0.0002 --num-threads 2 --val /work/data/ex/val --val-every 200 --no-progress
.venv/bin/python benchmarks/choose_finalised.py $R/skyeye_lowlr $R/final     # raw vs finalised best.pt, on val pseudolabels
$S export $R/final/shipped.pt --out models/skyeye_lite.onnx --overwrite
