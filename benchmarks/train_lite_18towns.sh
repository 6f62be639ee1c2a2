#!/bin/bash
# The shipped models continued on 18 towns (issue 18: data variety was the measured limit, 4 -> 10 towns gave SkyEye
# +1.9 and supervised +3.7 pp): train 11-14 + train_more 16-19, 24, 25 + train_more2 27-34 (benchmarks/make_towns.sh
# train_more2 300 27 ... 34; 5 400 frames), validated on val town 15 and the busy val town 20 (make_towns.sh val_busy
# 200 20: it holds trucks and two-wheelers, which town 15 lacks). Seeds 15 and 20 are the only ones tuned on; the
# held-out test towns 21, 22 are scored once at the end. Same recipe as the session-3 10-town continuation
# (models/README.md): --init the shipped weights, AdamW 5e-4 with the 0.75 / 0.9 milestones. SkyEye selects on the
# pseudolabels of the val towns (their BEV GT is only logged), the supervised reference on their BEV GT.
# Usage: [ROWS="skyeye supervised"] [STEPS=4000] [OUT=/work/runs/s6] bash benchmarks/train_lite_18towns.sh
# The supervised init is the session-3 run dir (models/ ships only its .onnx): SUPERVISED_INIT=CKPT elsewhere.
# PROFILE=YAML trains another shape (default lite); a profile that grows the init's network (rows at stride 4, BEV
# context: docs/training.md) starts from it with the added branches at 0, e.g. the session-7 growth run:
#   PROFILE=benchmarks/configs/lite_rows4.yaml ROWS=supervised SUPERVISED_INIT=/work/runs/s6/supervised/best.pt \
#     OUT=/work/runs/s7_rows4 bash benchmarks/train_lite_18towns.sh
# Resumable (`--resume` when RUN/last.pt exists; a row with its eval JSON is skipped). Then, by hand, if the held-out
# score beats the shipped one: `skyeye export RUN/best.pt` and `skyeye export --int8 ...` as in models/README.md.
set -euo pipefail
cd "$(dirname "$0")/.."
S=${SKYEYE:-.venv/bin/skyeye}
D=${DATA:-/work/data/ex}
OUT=${OUT:-/work/runs/s6}
STEPS=${STEPS:-4000}
for x in train train_more train_more2 val val_busy test; do
  [ -f "$D/$x/manifest.json" ] || { echo "train_lite_18towns.sh: $D/$x: no extract (see the header)" >&2; exit 2; }
done
mkdir -p "$OUT"
for row in ${ROWS:-skyeye supervised}; do
  case $row in
    skyeye) labels=pseudo; init=${SKYEYE_INIT:-models/skyeye_lite.pt};;
    supervised) labels=gt; init=${SUPERVISED_INIT:-/work/runs/s3_supervised/best.pt};;
    *) echo "train_lite_18towns.sh: unknown row '$row' (expected skyeye, supervised)" >&2; exit 2;;
  esac
  R=$OUT/$row
  [ -f "$OUT/eval_$row.json" ] && continue
  resume=""; [ -f "$R/last.pt" ] && resume="--resume"
  date -u; uptime
  $S train "$D/train" "$D/train_more" "$D/train_more2" --stage explicit --labels $labels --init "$init" --out "$R" \
    --profile "${PROFILE:-lite}" \
    --steps "$STEPS" --lr-explicit 0.0005 --num-threads 2 --val "$D/val" "$D/val_busy" --val-every 250 \
    --checkpoint-every 100 --no-progress $resume
  date -u; uptime
  $S evaluate "$R/best.pt" "$D/test" --baseline ipm --threads 2 --no-progress --name "${row}_18towns" --json "$OUT/eval_$row.json"
done
date -u; uptime
