"""``skyeye eval-depth``: predicted depth against depth_gt/ (abs rel, sq rel, RMSE, delta), metric."""

from __future__ import annotations

NAME = "eval-depth"
HELP = "score depth_pred/ against depth_gt/ of an extract (metric, no median scaling); JSON + Markdown table"


def add_arguments(p) -> None:
    p.add_argument("extract", metavar="DIR", help="extract directory with depth_gt/ and depth_pred/")
    p.add_argument("--out", metavar="JSON", help="result file (default DIR/depth_eval.json; the table goes to .md beside it)")
    p.add_argument("--max-depth", type=float, default=80.0, metavar="M", help="GT cap in metres (default 80)")
    p.add_argument("--min-depth", type=float, default=1e-3, metavar="M", help="GT floor in metres (default 0.001)")
    p.add_argument("--near", type=float, default=10.0, metavar="M",
                   help="range of the per-class 'near' columns (frames with fv_semantic/; default 10)")


def run(args) -> int:
    from skyeye_core.depth.evaluate import eval_depth
    from skyeye_core.errors import InputError

    if not 0 < args.min_depth < args.max_depth:
        raise InputError(f"--min-depth {args.min_depth} / --max-depth {args.max_depth}: expected 0 < min < max")
    if not args.near > 0:
        raise InputError(f"--near {args.near}: expected a range > 0 metres")
    eval_depth(args.extract, out=args.out, min_depth_m=args.min_depth, max_depth_m=args.max_depth, near_m=args.near)
    return 0
