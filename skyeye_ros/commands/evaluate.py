"""``skyeye evaluate``: BEV mIoU of a checkpoint or exported model on extracts with bev_gt/ (paper Table 1 layout)."""

from __future__ import annotations

NAME = "evaluate"
HELP = ("score a BEV model (checkpoint or .onnx) on the bev_gt/ of one or more extracts: one confusion matrix, "
        "per-class IoU and mIoU; --baseline ipm adds the flat-world baseline; JSON + Markdown table")


def add_arguments(p) -> None:
    p.add_argument("model", metavar="MODEL", help="checkpoint (RUN/last.pt) or exported .onnx; 'none' with --baseline "
                                                  "scores only the baseline")
    p.add_argument("extracts", metavar="DIR", nargs="+", help="extract directories with bev_gt/ (skyeye extract)")
    p.add_argument("--json", metavar="OUT", help="write the full result (per class, per extract, confusion) as JSON")
    p.add_argument("--markdown", metavar="OUT", help="write the Table 1 style Markdown table")
    p.add_argument("--baseline", choices=["ipm"], help="also score IPM (FV labels projected onto flat ground)")
    p.add_argument("--name", metavar="ROW", help="row name of the model in the table (default: run directory / file stem)")
    p.add_argument("--every", type=int, default=1, metavar="N", help="use every N-th GT frame (default 1: all)")
    p.add_argument("--max-frames", type=int, default=None, metavar="N", help="at most N GT frames per extract")
    p.add_argument("--threads", type=int, default=0, metavar="N", help="torch / onnxruntime threads (0 = default)")
    p.add_argument("--compare", metavar="MODEL2", help="also score MODEL2 (e.g. the int8 export) on the same frames and "
                   "print the per-class IoU difference MODEL2 - MODEL")
    p.add_argument("--no-level", action="store_true", help="feed the images of a pitched or rolled camera as recorded "
                   "(default: levelled by the manifest's T_base_cam, so the prediction lies in the GT's levelled grid)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    from skyeye_core.atomic import atomic_write_json, atomic_write_text
    from skyeye_core.errors import InputError
    from skyeye_core.evaluate import evaluate

    model = None if args.model.lower() == "none" else args.model
    if model is None and not args.baseline:
        raise InputError("MODEL 'none' needs --baseline ipm")
    if args.max_frames is not None and args.max_frames < 1:
        raise InputError(f"--max-frames {args.max_frames}: expected >= 1")
    if args.compare:
        from skyeye_core.export.compare import compare_models

        if model is None:
            raise InputError("--compare: needs a MODEL (not 'none')")
        res = compare_models(model, args.compare, args.extracts, baseline=args.baseline, every=args.every,
                             max_frames=args.max_frames, num_threads=args.threads, progress=not args.no_progress,
                             name=args.name, level=not args.no_level)
    else:
        res = evaluate(model, args.extracts, baseline=args.baseline, every=args.every, max_frames=args.max_frames,
                       num_threads=args.threads, progress=not args.no_progress, name=args.name,
                       level=not args.no_level)
    print(res["table_md"], end="")
    absent = [n for r in ([res["metrics"]] if res["metrics"] else []) + list(res["baselines"].values())
              for n, p in r["present"].items() if not p]
    if absent:
        print(f"absent from the GT of these frames: {', '.join(sorted(set(absent)))}")
    for who, bands in res.get("by_distance", {}).items():
        print(f"mIoU by forward distance, {who}: " + ", ".join(f"{k} m {v['miou']:.2f}" for k, v in bands.items()))
    print(f"{res['frames']} frames in {res['wall_s']:.1f} s")
    if args.json:
        atomic_write_json(args.json, res)
    if args.markdown:
        atomic_write_text(args.markdown, res["table_md"])
    return 0
