#!/bin/bash
# Screen a lite network shape (issue 18: which shape gets the long run) against the shipped shape's curve, without
# touching the held-out towns: the supervised protocol of the session-2 reference (BEV GT of towns 11-14, AdamW 1e-3,
# the 2 830-step schedule with milestones 0.75 / 0.9, seed 0, val town 15 every 200 steps), stopped at STOP steps, and
# its val curve printed beside the reference's (benchmarks/results/wave3_supervised_metrics.jsonl, same code and
# recipe: nothing in the trainer or lite.yaml changed since). Then the stopped run's best.pt on all 200 val frames
# with the per-distance bands. Only val town 15 is read for the decision; the held-out towns 21, 22 are not scored.
# Usage: PROFILE=benchmarks/configs/lite_context.yaml NAME=context [STOP=1000] [OUT=/work/runs/screen] \
#          bash benchmarks/screen_shape.sh      (resumable: an existing RUN/last.pt is continued)
set -euo pipefail
cd "$(dirname "$0")/.."
S=${SKYEYE:-.venv/bin/skyeye}
PROFILE=${PROFILE:?a model profile YAML}
NAME=${NAME:?a run name}
STOP=${STOP:-1000}
R=${OUT:-/work/runs/screen}/$NAME
resume=""; [ -f "$R/last.pt" ] && resume="--resume"
date -u; uptime
$S train /work/data/ex/train --stage explicit --labels gt --profile "$PROFILE" --out "$R" --steps 2830 \
  --stop-at-step "$STOP" --num-threads 2 --val /work/data/ex/val --val-every 200 --checkpoint-every 100 \
  --no-progress $resume
date -u; uptime
.venv/bin/python - "$R/metrics.jsonl" benchmarks/results/wave3_supervised_metrics.jsonl <<'PY'
import json, sys
def val(path):
    out = {}
    for line in open(path):
        r = json.loads(line)
        if r.get("split") == "val":
            out.setdefault(r["step"], r["miou"])
    return out
new, ref = val(sys.argv[1]), val(sys.argv[2])
print("step  val mIoU: candidate / reference shape")
for s in sorted(new):
    print(f"{s:5d}  {new[s]:6.2f} / {ref.get(s, float('nan')):6.2f}")
PY
$S evaluate "$R/best.pt" /work/data/ex/val --threads 2 --no-progress --name "screen_$NAME" --json "$R/eval_val.json"
date -u; uptime
