#!/bin/bash
# Table 3 (explicit-supervision ablation) on synthetic drives, lite profile, 2 threads: the BEV model trained on
# pseudolabels made without one part of the generator, everything else as the SkyEye row of Table 2 at 10 %
# (benchmarks/table2_fraction.sh 10 1500: implicit stage-1 init IMPLICIT, default RUNS/implicit_long/last.pt,
# 10 % of the labelled frames of towns 11-14, 1 500 steps = the paper's 50 epochs, best checkpoint on the val town's pseudolabels of the same variant), scored on
# the held-out towns 21 + 22. The full row is that Table 2 run (RUNS/table2_10pct/skyeye).
# Rows (skyeye_core/profiles/pseudolabels.yaml keys; the paper's Table 3 names):
#   no_accum  accumulate: false        "w/o accumulation" (t0 alone)
#   ipm       lift: ipm                "IPM instead of depth" (flat-ground back-projection)
#   points    dynamic_mode: points     "w/o clustering and w/o box"
#   cluster   dynamic_mode: cluster    "clustering w/o box"
# Each variant's pseudolabels go to RUNS/table3/V/pl_{train,val} (with their report.json against the BEV GT) and
# the training reads them through a view of the extract whose pseudolabels/ links there (bev_gt/ and depth_gt/
# are left out of the training view: no BEV ground truth in the chain).
# Usage: benchmarks/table3_rows.sh [ROW ...]   (default: all four; a row already evaluated is skipped; resumable)
set -euo pipefail
cd "$(dirname "$0")/.."
S=${SKYEYE:-.venv/bin/skyeye}
RUNS=${RUNS:-/work/runs}
T=$RUNS/table3
IMPLICIT=${IMPLICIT:-$RUNS/implicit_long/last.pt}
declare -A KEY=([no_accum]="accumulate: false" [ipm]="lift: ipm" [points]="dynamic_mode: points"
                [cluster]="dynamic_mode: cluster")
rows=("$@"); [ ${#rows[@]} -eq 0 ] && rows=(no_accum ipm points cluster)
view() {  # SRC DST PSEUDOLABELS: a view of extract SRC without bev_gt/, depth_gt/, pseudolabels/ -> PSEUDOLABELS
  local src=$1 dst=$2 pl=$3
  [ -d "$dst" ] && return 0
  mkdir -p "$dst.tmp"
  for e in "$src"/*; do
    case $(basename "$e") in bev_gt|depth_gt|pseudolabels) ;; *) ln -s "$(readlink -f "$e")" "$dst.tmp/";; esac
  done
  ln -s "$(readlink -f "$pl")" "$dst.tmp/pseudolabels"
  mv "$dst.tmp" "$dst"
}
for row in "${rows[@]}"; do
  [ -n "${KEY[$row]:-}" ] || { echo "table3_rows.sh: unknown row '$row' (expected: ${!KEY[*]})" >&2; exit 2; }
  D=$T/$row
  [ -f "$D/eval.json" ] && { echo "[$row] done, skipped"; continue; }
  mkdir -p "$D"
  echo "${KEY[$row]}" > "$D/pseudolabels.yaml"
  for split in train val; do
    date -u; uptime
    $S pseudolabel /work/data/ex/$split --config "$D/pseudolabels.yaml" --out "$D/pl_$split" --workers 2 --quiet
  done
  view /work/data/ex/train "$D/train_view" "$D/pl_train"
  view /work/data/ex/val "$D/val_view" "$D/pl_val"
  date -u; uptime
  resume=""; [ -f "$D/run/last.pt" ] && resume="--resume"
  $S train "$D/train_view" --stage explicit --labels pseudo --init "$IMPLICIT" --out "$D/run" \
    --percent 10 --steps 1500 --num-threads 2 --val "$D/val_view" --val-every 150 --checkpoint-every 100 \
    --no-progress $resume
  date -u; uptime
  $S evaluate "$D/run/best.pt" /work/data/ex/test --threads 2 --no-progress --name "table3_$row" --json "$D/eval.json"
done
date -u; uptime
