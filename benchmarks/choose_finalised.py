"""Pick the shipped checkpoint of a run: ``best.pt`` as trained vs finalised (precise BN + logit adjustment).

Judged on the val seed's PSEUDOLABELS only: a model shipped as "no BEV ground truth in its making" may not be
chosen on BEV GT (its GT mIoU is printed for the record). Usage::

    python benchmarks/choose_finalised.py RUN OUT [--train DIR ...] [--val DIR ...] [--frames N]

``--train``: the run's training extracts (precise BN calibrates on them, as ``finalise_run`` does at the end of a
run); ``--val``: the val extracts (their pseudolabels judge; ``--frames`` at most, spread over them).

Writes ``OUT/raw.pt``, ``OUT/finalised.pt``, ``OUT/shipped.pt`` (the chosen one) and ``OUT/choice.json``.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import torch

from skyeye_core.model.checkpoint import load_checkpoint
from skyeye_core.train.precise_bn import finalise_run
from skyeye_core.train.validate import ValSet


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--train", nargs="+", default=["/work/data/ex/train"], help="extracts whose frames calibrate precise BN")
    ap.add_argument("--val", nargs="+", default=["/work/data/ex/val"], help="val extracts with pseudolabels/")
    ap.add_argument("--frames", type=int, default=200, help="val frames at most (default 200)")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    args.out.mkdir(parents=True, exist_ok=True)
    raw, fin = args.out / "raw.pt", args.out / "finalised.pt"
    shutil.copy(args.run / "best.pt", raw)
    shutil.copy(args.run / "best.pt", fin)
    finalise_run(fin, args.train, "explicit")
    res: dict = {"run": str(args.run), "train": args.train, "val": args.val}
    for name, path in (("raw", raw), ("finalised", fin)):
        net, extra = load_checkpoint(path)
        r = ValSet(args.val, "pseudo", args.frames, net.cfg.grid).run(net)
        res[name] = {"step": extra.get("step"), "miou_pseudo": r["miou"], "miou_gt": r.get("miou_gt"),
                     "per_class_gt": r.get("per_class_gt"), "frames": r["frames"]}
        print(name, json.dumps(res[name]), flush=True)
    choice = max(("raw", "finalised"), key=lambda k: res[k]["miou_pseudo"])
    shutil.copy(args.out / f"{choice}.pt", args.out / "shipped.pt")
    res["choice"] = choice
    (args.out / "choice.json").write_text(json.dumps(res, indent=1))
    print("choice", choice)


if __name__ == "__main__":
    main()
