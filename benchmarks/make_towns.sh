#!/bin/bash
# More synthetic towns with the busy population (benchmarks/configs/sim_busy_population.yaml: trucks x2.5, persons and
# two-wheelers x2), 704x192, jpeg + 16UC1 depth, extracted with the lite grid into ROOT/ex/NAME, geometric pseudolabels.
# The generic form of make_more_train_towns.sh (session 3, seeds 16-19, 24, 25). Resumable: a bag that exists is kept
# (simulate writes a bag atomically), an extract with a manifest is kept, pseudolabels with the same parameters resume.
# Seeds and their splits (a seed may only be made again into its own split; a new seed is added here first):
# 5 sample drive, 11-14 train, 15 val, 16-19 24 25 train_more, 20 val_busy, 21 22 held-out test, 23 pitched test,
# 26 miscalibrated, 27-34 train_more2.
# Usage: [ROOT=/work/data] bash benchmarks/make_towns.sh NAME FRAMES SEED [SEED ...]
#   e.g. bash benchmarks/make_towns.sh train_more2 300 27 28 29 30 31 32 33 34   (8 towns, 2 400 frames)
#        bash benchmarks/make_towns.sh val_busy 200 20                             (a val town holding every class)
# A bag is keyed by its seed only: one made earlier with another frame count is kept as it is.
set -euo pipefail
cd "$(dirname "$0")/.."
NAME=${1:?name}; FRAMES=${2:?frames}; shift 2
[ $# -gt 0 ] || { echo "make_towns.sh: no seeds given" >&2; exit 2; }
declare -A SPLIT=([5]=sample [11]=train [12]=train [13]=train [14]=train [15]=val [16]=train_more [17]=train_more
  [18]=train_more [19]=train_more [24]=train_more [25]=train_more [20]=val_busy [21]=test [22]=test [23]=test_pitch3
  [26]=miscal [27]=train_more2 [28]=train_more2 [29]=train_more2 [30]=train_more2 [31]=train_more2 [32]=train_more2
  [33]=train_more2 [34]=train_more2)
declare -A seen=()
for s in "$@"; do
  [[ $s =~ ^[0-9]+$ ]] || { echo "make_towns.sh: seed '$s': expected a non-negative integer" >&2; exit 2; }
  [ -z "${seen[$s]:-}" ] || { echo "make_towns.sh: seed $s given twice" >&2; exit 2; }
  seen[$s]=1
  owner=${SPLIT[$s]:-}
  if [ -n "$owner" ] && [ "$owner" != "$NAME" ]; then
    echo "make_towns.sh: seed $s belongs to split '$owner', not '$NAME' (see the header)" >&2; exit 2
  fi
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
rc=0; wait $p1 || rc=$?; [ -z "$p2" ] || wait $p2 || rc=$?  # both lanes end before a failure stops the script
[ $rc -eq 0 ] || { echo "make_towns.sh: a simulation failed (exit $rc)" >&2; exit $rc; }
bags=(); for s in "$@"; do bags+=("$ROOT/bags/town$s"); done
[ -f "$ROOT/ex/$NAME/manifest.json" ] || $S extract "${bags[@]}" --out "$ROOT/ex/$NAME" --grid lite --workers 2 --no-progress
$S pseudolabel "$ROOT/ex/$NAME" --depth geometric --workers 2 --quiet
