#!/bin/bash
# More synthetic towns with the busy population (benchmarks/configs/sim_busy_population.yaml: trucks x2.5, persons and
# two-wheelers x2), 704x192, jpeg + 16UC1 depth, extracted with the lite grid into ROOT/ex/NAME, geometric pseudolabels.
# The generic form of make_more_train_towns.sh (session 3, seeds 16-19, 24, 25). Resumable: a bag that exists is kept
# (simulate writes a bag atomically), an extract with a manifest is kept, pseudolabels with the same parameters resume.
# Seeds already taken (never reuse them for training): 5 sample drive, 11-14 train, 15 val, 16-19 24 25 train_more,
# 21 22 held-out test, 23 pitched test, 26 miscalibrated.
# Usage: [ROOT=/work/data] bash benchmarks/make_towns.sh NAME FRAMES SEED [SEED ...]
#   e.g. bash benchmarks/make_towns.sh train_more2 300 27 28 29 30 31 32 33 34   (8 towns, 2 400 frames)
#        bash benchmarks/make_towns.sh val_busy 200 20                             (a val town holding every class)
set -euo pipefail
cd "$(dirname "$0")/.."
NAME=${1:?name}; FRAMES=${2:?frames}; shift 2
[ $# -gt 0 ] || { echo "make_towns.sh: no seeds given" >&2; exit 2; }
for s in "$@"; do
  case " 5 11 12 13 14 15 16 17 18 19 21 22 23 24 25 26 " in
    *" $s "*) echo "make_towns.sh: seed $s is taken (see the header)" >&2; exit 2;;
  esac
done
ROOT=${ROOT:-/work/data}
S=${SKYEYE:-.venv/bin/skyeye}
CFG=benchmarks/configs/sim_busy_population.yaml
mkdir -p "$ROOT/bags" "$ROOT/ex"
sim() { [ -d "$ROOT/bags/town$1" ] || $S simulate --out "$ROOT/bags/town$1" --frames "$FRAMES" --size 704x192 --seed "$1" \
          --config $CFG --compressed --depth-format 16UC1 --quiet; }
lane() { for s in "$@"; do sim "$s"; done; }
seeds=("$@"); even=(); odd=()
for i in "${!seeds[@]}"; do if (( i % 2 )); then odd+=("${seeds[$i]}"); else even+=("${seeds[$i]}"); fi; done
lane "${even[@]}" & p1=$!
p2=""; if [ ${#odd[@]} -gt 0 ]; then lane "${odd[@]}" & p2=$!; fi
wait $p1; [ -z "$p2" ] || wait $p2  # a failed simulation stops the script (set -e)
bags=(); for s in "$@"; do bags+=("$ROOT/bags/town$s"); done
[ -f "$ROOT/ex/$NAME/manifest.json" ] || $S extract "${bags[@]}" --out "$ROOT/ex/$NAME" --grid lite --workers 2 --no-progress
$S pseudolabel "$ROOT/ex/$NAME" --depth geometric --workers 2 --quiet
