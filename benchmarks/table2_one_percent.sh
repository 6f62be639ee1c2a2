#!/bin/bash
# Table 2 at 1 % of the labels (lite profile, 2 threads): SkyEye (implicit stage-1 init), SkyEye* (no implicit
# pretraining) and the supervised model, each 300 steps = the paper's 100 epochs over the 1 % subset (12 frames,
# 3 per town, batch 4), best checkpoint by the val curve (seed 15: pseudolabels for the two SkyEye runs, BEV GT for
# the supervised one), scored on the held-out towns 21 + 22.
# The implicit init is the stage-1 run of the shipped model (benchmarks/train_lite_wave3.sh, RUNS/implicit/last.pt).
set -euo pipefail
cd "$(dirname "$0")/.."
S=${SKYEYE:-.venv/bin/skyeye}
R=${RUNS:-/work/runs}/table2_1pct
mkdir -p $R
common="--percent 1 --steps 300 --num-threads 2 --val /work/data/ex/val --val-every 50 --checkpoint-every 100 --no-progress"
date -u; uptime
$S train /work/data/ex/train --stage explicit --labels pseudo --init ${RUNS:-/work/runs}/implicit/last.pt --out $R/skyeye $common
date -u; uptime
$S train /work/data/ex/train --stage explicit --labels pseudo --out $R/skyeye_noimpl $common
date -u; uptime
$S train /work/data/ex/train --stage explicit --labels gt --out $R/supervised $common
for run in skyeye skyeye_noimpl supervised; do
  date -u; uptime
  $S evaluate $R/$run/best.pt /work/data/ex/test --threads 2 --no-progress --name "${run}_1pct" --json $R/eval_$run.json
done
date -u; uptime
