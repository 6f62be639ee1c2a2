#!/bin/bash
# Extra training towns (third wave, session 3): seeds 16, 17, 18, 19, 24, 25, 300 frames each, 704x192, with the busier
# population of benchmarks/configs/sim_busy_population.yaml (trucks x2.5, persons and two-wheelers x2). Never the
# val seed 15, the held-out 21/22, the pitched 23 or the sample drive's 5. Extracted with the lite grid into
# ROOT/ex/train_more and given geometric pseudolabels, so `skyeye train ROOT/ex/train ROOT/ex/train_more` sees 10 towns.
# Usage: bash benchmarks/make_more_train_towns.sh [ROOT]   (default ROOT=/work/data)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=${1:-/work/data}
S=${SKYEYE:-.venv/bin/skyeye}
CFG=benchmarks/configs/sim_busy_population.yaml
mkdir -p "$ROOT/bags"
sim() { $S simulate --out "$ROOT/bags/town$1" --frames 300 --size 704x192 --seed "$1" --config $CFG --compressed --depth-format 16UC1 --quiet; }
(sim 16; sim 18; sim 24) &
(sim 17; sim 19; sim 25) &
wait
$S extract "$ROOT"/bags/town{16,17,18,19,24,25} --out "$ROOT/ex/train_more" --grid lite --workers 2 --no-progress
$S pseudolabel "$ROOT/ex/train_more" --depth geometric --workers 2
