#!/bin/bash
# Issue 19's timing rows in one run on idle cores (about 5 minutes; nothing else may run beside it):
#   1. ORT latency: the second-wave model (git 8a6ef4f), the shipped fp32 and int8 lite files, 1 and 2 threads,
#      opt level all, no spinning, 30 frames of the val town (profile_onnx.py; ratios in the same run);
#   2. offline replay frames/s and --through-node drops at the recorded 10 Hz, int8 model, 2 threads (bench_replay.py);
#   3. the fused map's CPU time per frame on one pinned core (bench_fusion.py --speed-only);
#   4. the node's peak RSS and latency with the int8 model (bench_node.py, the 30 Hz native scenario).
# Usage: [TAG=s6] [VAL=/work/data/ex/val] bash benchmarks/issue19_timings.sh  -> benchmarks/results/wave3_${TAG}_*.json
# The load average is printed before each step and recorded in each JSON.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
TAG=${TAG:-s6}
VAL=${VAL:-/work/data/ex/val}
R=benchmarks/results
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-61}
[ -f "$VAL/manifest.json" ] || { echo "issue19_timings.sh: $VAL: no extract (VAL=an extract directory)" >&2; exit 2; }
old=$(mktemp -d)/second_wave.onnx
trap 'rm -rf "$(dirname "$old")"' EXIT
git show 8a6ef4f:models/skyeye_lite.onnx > "$old"
date -u; uptime
$PY benchmarks/profile_onnx.py "$old" models/skyeye_lite.onnx models/skyeye_lite_int8.onnx --frames 30 \
  --extract "$VAL" --threads 1,2 --spin off --opt-levels all --out "$R/wave3_${TAG}_profile_onnx.json" > /dev/null
date -u; uptime
$PY benchmarks/bench_replay.py --model models/skyeye_lite_int8.onnx --threads 2 --out "$R/wave3_${TAG}_replay_int8.json"
date -u; uptime
$PY benchmarks/bench_fusion.py --extract synthetic --speed-only --frames 200 --out "$R/wave3_${TAG}_fusion_speed.json"
date -u; uptime
$PY benchmarks/bench_node.py --model models/skyeye_lite_int8.onnx --num-threads 2 --only native30t2 \
  --out "$R/wave3_${TAG}_node_int8.json"
date -u; uptime
