#!/bin/bash
# The synthetic splits every second-wave benchmark and shipped model uses (2026-12-16):
#   train = town seeds 11, 12, 13, 14 (300 frames each), val = seed 15 (200 frames; the ONLY seed tuned on),
#   test  = seeds 21, 22 (200 frames each; held out: reported, never tuned on). 704x192, jpeg + 16UC1 depth,
#   lite-grid BEV GT. Usage: bash benchmarks/make_synthetic_splits.sh [ROOT]   (default ROOT=/work/data)
# Measured: 170 s simulate + 97 s extract on the 2-core box (load 4-5); ~430 MB under ROOT.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=${1:-/work/data}
S=${SKYEYE:-.venv/bin/skyeye}
mkdir -p "$ROOT/bags" "$ROOT/ex"
sim() { $S simulate --out "$ROOT/bags/town$1" --frames "$2" --size 704x192 --seed "$1" --compressed --depth-format 16UC1 --quiet; }
(sim 11 300; sim 13 300; sim 15 200; sim 22 200) &
(sim 12 300; sim 14 300; sim 21 200) &
wait
$S extract "$ROOT"/bags/town1{1,2,3,4} --out "$ROOT/ex/train" --grid lite --workers 2 --no-progress &
$S extract "$ROOT/bags/town15" --out "$ROOT/ex/val" --grid lite --no-progress &
wait
$S extract "$ROOT/bags/town21" "$ROOT/bags/town22" --out "$ROOT/ex/test" --grid lite --workers 2 --no-progress
touch "$ROOT/READY"
