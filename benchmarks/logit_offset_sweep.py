"""Undo a BEV model's logit adjustment by a fraction ``tau`` and score each on the frames of one extract.

The end-of-run logit adjustment (docs/training.md) subtracts ``log w_c`` (``BEV_CLASS_WEIGHTS``) from the BEV
classifier's bias; ``tau = 1`` adds it back (the model as trained), ``tau = 0`` is the finalised model. Each
frame is run once; every ``tau`` is an argmax of the same logits, scored against the extract's pseudolabels (the
only selection signal a no-BEV-GT model may use) and, logged for the record, its BEV ground truth. Usage::

    python benchmarks/logit_offset_sweep.py CKPT EXTRACT OUT.json [--every 2] [--threads 1]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from skyeye_core.atomic import atomic_write_text
from skyeye_core.classes import BEV_CLASS_WEIGHTS, BEV_CLASSES
from skyeye_core.data.extract import Extract
from skyeye_core.evaluate.bev_metrics import BevMetrics
from skyeye_core.evaluate.predictors import prepare_frame
from skyeye_core.model.checkpoint import load_checkpoint

TAUS = (0.0, 0.25, 0.5, 0.75, 1.0)


def sweep(ckpt: Path, extract: Path, every: int = 1, taus=TAUS) -> dict:
    """``{"tau_label": {"miou", "per_class"}, ...}`` for label in pseudo / gt (where the extract has them)."""
    net, extra = load_checkpoint(ckpt)
    if not extra.get("logit_adjusted"):
        raise SystemExit(f"logit_offset_sweep.py: {ckpt}: not logit-adjusted (extra['logit_adjusted'] unset), so "
                         "tau = 1 would not be the model as trained; give a finalised explicit-stage checkpoint")
    net.eval()
    log_w = torch.log(torch.tensor(BEV_CLASS_WEIGHTS, dtype=torch.float32))[:, None, None]  # (C, 1, 1)
    ex = Extract(extract)
    frames = [f.index for f in ex.frames if ex.path("bev_gt", f.index).is_file()][::every]
    meters = {(t, k): BevMetrics() for t in taus for k in ("pseudo", "gt")}
    t0 = time.perf_counter()
    with torch.no_grad():
        for i in frames:
            img, K = prepare_frame(ex.rgb(i), ex.K_of(i), tuple(net.cfg.image_wh))
            x = torch.from_numpy(np.ascontiguousarray(img)).permute(2, 0, 1)[None].float() / 255.0
            k = torch.as_tensor(K, dtype=torch.float32)[None]
            logits = net(x, k, heads=("bev",)).bev_logits[0]  # (C, Z, X)
            gt = ex.bev_gt(i)
            pl = ex.pseudolabel(i) if ex.path("pseudolabels", i).is_file() else None
            for t in taus:
                pred = (logits + t * log_w).argmax(0).to(torch.uint8).numpy()
                meters[(t, "gt")].update(pred, gt)
                if pl is not None:
                    meters[(t, "pseudo")].update(pred, pl)
    out = {"checkpoint": str(ckpt), "logit_adjusted": bool(extra.get("logit_adjusted")), "extract": str(extract),
           "frames": len(frames), "wall_s": round(time.perf_counter() - t0, 1), "scores": {}}
    for (t, lab), m in meters.items():
        if m.frames:
            r = m.result()
            out["scores"][f"{t}_{lab}"] = {"tau": t, "labels": lab, "miou": r["miou"], "per_class": r["per_class"]}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ckpt", type=Path)
    ap.add_argument("extract", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--every", type=int, default=1, help="every n-th frame with BEV GT")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    if args.every < 1:
        ap.error(f"--every {args.every}: expected >= 1")
    torch.set_num_threads(args.threads)
    res = sweep(args.ckpt, args.extract, args.every)
    for s in res["scores"].values():
        print(f"tau {s['tau']:4.2f} {s['labels']:6s} mIoU {s['miou']:6.2f}  "
              + " ".join(f"{c} {s['per_class'][c]:.1f}" for c in BEV_CLASSES))
    atomic_write_text(args.out, json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
