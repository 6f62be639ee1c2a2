"""Self-supervised metric depth (``lite``) on synthetic drives: training time, loss curve, held-out accuracy.

Pipeline, every step through the ``skyeye`` CLI:

1. ``skyeye simulate`` records drives with seeds ``--train-seeds`` and the held-out ``--test-seed``
   (704x192, 10 Hz, every DESIGN topic) into --cache-dir;
2. ``skyeye extract`` turns the training bags into one extract (one scene per bag) and the
   held-out bag into another;
3. ``skyeye train-depth --profile lite`` (torch threads = --threads) with the held-out extract as
   ``--val`` (abs rel / delta<1.25 at each checkpoint in the curve);
4. ``skyeye predict-depth`` + ``skyeye eval-depth`` on the held-out drive: metric, no median
   scaling, GT capped at 80 m (and 65.5 m by the uint16 depth PNG).

Targets (issue 5): abs rel <= 0.12 and delta<1.25 >= 0.85 on the held-out seed.

Run: ``.venv/bin/python benchmarks/bench_depth.py`` -> benchmarks/results/depth.json
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
from _common import skyeye  # noqa: E402

RESULTS = REPO / "benchmarks" / "results" / "depth.json"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--train-seeds", default="0,1,2")
    ap.add_argument("--test-seed", type=int, default=3)
    ap.add_argument("--frames", type=int, default=150, help="frames per drive")
    ap.add_argument("--size", default="704x192")
    ap.add_argument("--profile", default="lite")
    ap.add_argument("--steps", type=int, help="override the profile's train.steps")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--time-limit-min", type=float, default=25.0, help="training wall-time bound (checkpoint kept)")
    ap.add_argument("--cache-dir", default=str(Path(tempfile.gettempdir()) / "skyeye_bench_depth"))
    ap.add_argument("--stage", choices=("data", "all"), default="all", help="data: only simulate + extract")
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args()
    cache = Path(args.cache_dir)
    cache.mkdir(parents=True, exist_ok=True)
    seeds = [int(s) for s in args.train_seeds.split(",")]
    timings = {}

    def bag(seed: int) -> Path:
        p = cache / f"drive_seed{seed}_{args.frames}_{args.size}"
        if not p.exists():
            timings[f"simulate_seed{seed}_s"] = round(skyeye("simulate", "--out", str(p), "--frames", str(args.frames),
                                                             "--size", args.size, "--seed", str(seed), "--quiet"), 1)
        return p

    train_bags = [bag(s) for s in seeds]
    test_bag = bag(args.test_seed)
    train_ex = cache / f"train_{'_'.join(map(str, seeds))}_{args.frames}_{args.size}"
    test_ex = cache / f"test_{args.test_seed}_{args.frames}_{args.size}"
    if not train_ex.exists():
        timings["extract_train_s"] = round(skyeye("extract", *map(str, train_bags), "--out", str(train_ex), "--no-progress"), 1)
    if not test_ex.exists():
        timings["extract_test_s"] = round(skyeye("extract", str(test_bag), "--out", str(test_ex), "--no-progress"), 1)
    if args.stage == "data":
        return 0
    tag = f"{args.profile}_{args.steps or 'profile'}steps_{args.threads}thr"
    ckpt = cache / f"depth_{tag}.pt"
    train_cmd = ["train-depth", str(train_ex), "--profile", args.profile, "--out", str(ckpt), "--val", str(test_ex),
                 "--threads", str(args.threads), "--no-progress"]
    if args.steps:
        train_cmd += ["--steps", str(args.steps)]
    if args.time_limit_min:
        train_cmd += ["--time-limit-min", str(args.time_limit_min)]
    reused = False
    if ckpt.exists():
        sys.path.insert(0, str(REPO))
        from skyeye_core.depth.checkpoint import load_checkpoint

        reused = bool(load_checkpoint(ckpt).get("complete"))
    if reused and Path(args.out).is_file():  # keep the timings of the run that trained it
        timings.update(json.loads(Path(args.out).read_text()).get("timings_s", {}))
        print(f"{ckpt}: already trained; re-scoring it")
    else:
        timings["train_wall_s"] = round(skyeye(*train_cmd), 1)
    timings["predict_wall_s"] = round(skyeye("predict-depth", str(test_ex), "--checkpoint", str(ckpt), "--overwrite",
                                             "--threads", str(args.threads), "--no-progress"), 1)
    eval_json = cache / f"eval_{tag}.json"
    skyeye("eval-depth", str(test_ex), "--out", str(eval_json))
    ev = json.loads(eval_json.read_text())
    curve = json.loads((cache / f"depth_{tag}.curve.json").read_text())
    result = {
        "benchmark": "depth",
        "date": datetime.date.today().isoformat(),
        "machine": f"2-core CPU dev box ({platform.machine()}, {os.cpu_count()} cpus visible, shared; torch threads {args.threads})",
        "command": " ".join([".venv/bin/python benchmarks/bench_depth.py", *sys.argv[1:]]),
        "data": {"train_seeds": seeds, "test_seed": args.test_seed, "frames_per_drive": args.frames, "image_size": args.size},
        "profile": args.profile,
        "train_steps_planned": curve["steps"],
        "train_steps_done": curve["curve"][-1]["step"] if curve["curve"] else 0,
        "train_elapsed_s": round(curve["elapsed_s"], 1),
        "timings_s": timings,
        "heldout": {"mean": ev["mean"], "pooled": ev["pooled"], "bands": ev["bands"], "images": ev["images"],
                    "median_scaling": ev["median_scaling"], "max_depth_m": ev["max_depth_m"]},
        "targets": {"abs_rel_max": 0.12, "a1_min": 0.85},
        "meets_targets": ev["mean"]["abs_rel"] <= 0.12 and ev["mean"]["a1"] >= 0.85,
        "curve": curve["curve"],
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out}: abs rel {ev['mean']['abs_rel']:.3f}, delta<1.25 {ev['mean']['a1']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
