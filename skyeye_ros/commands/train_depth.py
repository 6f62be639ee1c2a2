"""``skyeye train-depth``: train the self-supervised metric depth network on extract directories."""

from __future__ import annotations

NAME = "train-depth"
HELP = "train the self-supervised depth network (photometric loss, odometry poses) on extract directories"


def add_arguments(p) -> None:
    p.add_argument("extracts", nargs="+", metavar="DIR", help="extract directories (skyeye extract)")
    p.add_argument("--profile", default="lite", metavar="P", help="depth profile: lite, paper or a YAML file (default lite)")
    p.add_argument("--out", required=True, metavar="CKPT", help="checkpoint to write (resumed when it exists unfinished)")
    p.add_argument("--steps", type=int, metavar="N", help="override the profile's train.steps")
    p.add_argument("--size", metavar="WxH", help="override the profile's training resolution image_wh (multiples of 32)")
    p.add_argument("--val", nargs="+", metavar="DIR", help="extracts with depth_gt/ scored at each checkpoint (curve only)")
    p.add_argument("--time-limit-min", type=float, metavar="MIN",
                   help="stop after MIN minutes of training (checkpoint kept unfinished; rerun to continue)")
    p.add_argument("--threads", type=int, metavar="N", help="torch threads (default: the profile's train.num_threads)")
    p.add_argument("--init", metavar="CKPT", help="start a new run from this depth checkpoint's weights (same network; "
                   "e.g. models/depth_lite.pt on a new machine); ignored when --out is resumed")
    p.add_argument("--overwrite", action="store_true", help="start from scratch even if CKPT exists")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    import argparse

    from skyeye_core.depth.train import train_depth
    from skyeye_core.errors import InputError

    from ._args import size_wh

    image_wh = None
    if args.size:
        try:
            image_wh = size_wh(args.size)
        except argparse.ArgumentTypeError as exc:
            raise InputError(f"--size: {exc}") from None
    train_depth(args.extracts, args.profile, args.out, steps=args.steps, val=args.val, overwrite=args.overwrite,
                image_wh=image_wh, init=args.init,
                num_threads=args.threads, progress=not args.no_progress,
                time_limit_s=None if args.time_limit_min is None else 60.0 * args.time_limit_min)
    return 0
