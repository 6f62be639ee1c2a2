#!/bin/bash
# A second set of pseudolabels beside the first without touching it: VIEW/<split> holds symlinks to every entry of
# SRC/<split> except pseudolabels/, which `skyeye pseudolabel VIEW/<split> --config CONFIG` then writes anew. Train and
# evaluate on VIEW as on SRC (DATA=VIEW bash benchmarks/train_lite_18towns.sh).
# Usage: bash benchmarks/pseudolabel_view.sh SRC VIEW CONFIG SPLIT [SPLIT ...]   (splits without pseudolabels: test)
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 4 ] || { echo "usage: pseudolabel_view.sh SRC VIEW CONFIG SPLIT [SPLIT ...]" >&2; exit 2; }
SRC=$1; VIEW=$2; CONFIG=$3; shift 3
[ -f "$CONFIG" ] || { echo "pseudolabel_view.sh: $CONFIG: no such config" >&2; exit 2; }
for x in "$@"; do
  [ -f "$SRC/$x/manifest.json" ] || { echo "pseudolabel_view.sh: $SRC/$x: no extract" >&2; exit 2; }
  mkdir -p "$VIEW/$x"
  for e in "$SRC/$x"/*; do
    n=$(basename "$e"); [ "$n" = pseudolabels ] && continue
    [ -e "$VIEW/$x/$n" ] || ln -s "$(realpath "$e")" "$VIEW/$x/$n"
  done
  if [ -d "$SRC/$x/pseudolabels" ]; then
    date -u; uptime
    ${SKYEYE:-.venv/bin/skyeye} pseudolabel "$VIEW/$x" --depth geometric --config "$CONFIG" --workers 2 --quiet
  fi
done
