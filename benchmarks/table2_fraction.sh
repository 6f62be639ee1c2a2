#!/bin/bash
# Table 2 at one label fraction (lite profile, 2 threads): SkyEye (implicit stage-1 init), SkyEye* (no implicit
# pretraining, ImageNet backbone) and the supervised model, each trained for the paper's epochs at that fraction
# (Table 2 protocol: 100 epochs at 1 %, 50 at 10 %; STEPS = epochs x ceil(subset frames / batch 4)) on the training
# towns 11-14, best checkpoint by the val curve (seed 15: pseudolabels for the two SkyEye runs, BEV GT for the
# supervised one), scored on the held-out towns 21 + 22.
# Usage: [ROWS="skyeye skyeye_noimpl supervised"] [IMPLICIT=CKPT] [OUT=DIR] [SEED=0] benchmarks/table2_fraction.sh PERCENT STEPS [VAL_EVERY]
#   1 %:  12 frames (3 per town)  -> 100 epochs x 3 steps  = 300 steps
#   10 %: 120 frames (30 per town) -> 50 epochs x 30 steps = 1 500 steps
#   100 %: 1 200 frames; the supervised 4-town reference's schedule, 2 830 steps (models/README.md)
# The implicit init (IMPLICIT, default RUNS/implicit_long/last.pt) is the stage-1 run of the shipped model
# (benchmarks/train_lite_wave3.sh, RUNS/implicit: 300 steps) continued for 1 200 steps on the same towns:
#   skyeye train /work/data/ex/train --stage implicit --init RUNS/implicit/last.pt --out RUNS/implicit_long \
#     --steps 1200 --num-threads 2 --val /work/data/ex/val --val-every 150
# (the 1 % rows of session 3 used RUNS/implicit itself: IMPLICIT=RUNS/implicit/last.pt).
# Resumable: a run whose last.pt holds STEPS is skipped by `skyeye train --resume`, a run already evaluated is skipped.
set -euo pipefail
cd "$(dirname "$0")/.."
P=${1:?percent}
STEPS=${2:?steps}
VE=${3:-$(( STEPS / 6 > 50 ? STEPS / 6 : 50 ))}
S=${SKYEYE:-.venv/bin/skyeye}
RUNS=${RUNS:-/work/runs}
R=${OUT:-$RUNS/table2_${P}pct}
IMPLICIT=${IMPLICIT:-$RUNS/implicit_long/last.pt}  # SkyEye's stage-1 weights
mkdir -p "$R"
common="--percent $P --steps $STEPS --num-threads 2 --val /work/data/ex/val --val-every $VE --checkpoint-every 100 --no-progress --seed ${SEED:-0}"
train() {  # NAME ARGS...
  local name=$1; shift
  [ -f "$R/eval_$name.json" ] && return 0
  date -u; uptime
  local resume=""
  [ -f "$R/$name/last.pt" ] && resume="--resume"
  $S train /work/data/ex/train --stage explicit --out "$R/$name" $common $resume "$@"
  date -u; uptime
  $S evaluate "$R/$name/best.pt" /work/data/ex/test --threads 2 --no-progress \
    --name "${name}_${P}pct" --json "$R/eval_$name.json"
}
for row in ${ROWS:-skyeye skyeye_noimpl supervised}; do
  case $row in
    skyeye) train skyeye --labels pseudo --init "$IMPLICIT";;
    skyeye_noimpl) train skyeye_noimpl --labels pseudo;;
    supervised) train supervised --labels gt;;
    *) echo "table2_fraction.sh: unknown row '$row' (expected skyeye, skyeye_noimpl, supervised)" >&2; exit 2;;
  esac
done
date -u; uptime
