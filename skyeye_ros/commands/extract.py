"""``skyeye extract``: bags -> extract directory (frames, poses, FV labels, windows)."""

from __future__ import annotations

from ._args import size_wh

NAME = "extract"
HELP = "extract frames, odometry poses, FV labels and training windows from bags into an extract directory"


def _ints(text: str) -> tuple[int, ...]:
    import argparse

    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None


def add_arguments(p) -> None:
    p.add_argument("bags", nargs="*", metavar="BAG", help="rosbag2 directories, .mcap or ROS 1 .bag files "
                   "(with --merge: shard directories; default: every OUT.shard-I-of-N)")
    p.add_argument("--out", required=True, metavar="DIR", help="extract directory to write")
    p.add_argument("--topics", metavar="YAML", help="topic map (default msg_configs/topics_default.yaml)")
    p.add_argument("--size", type=size_wh, metavar="WxH", help="output image size (default: as recorded)")
    p.add_argument("--every", type=int, default=1, metavar="N", help="keep every N-th frame of each scene")
    p.add_argument("--shard", metavar="i/n", help="write only shard i of n (0-based); merge with --merge")
    p.add_argument("--workers", type=int, default=1, metavar="K", help="threads decoding/encoding frames")
    p.add_argument("--merge", action="store_true", help="merge the shards OUT.shard-I-of-N into OUT")
    p.add_argument("--label-tolerance-ms", type=float, default=0.0, metavar="MS",
                   help="match FV labels to the nearest image within MS (default 0: exact header stamp)")
    p.add_argument("--gt-tolerance-ms", type=float, default=0.0, metavar="MS", help="the same for depth/BEV GT")
    p.add_argument("--scene-gap-s", type=float, default=1.0, metavar="S", help="image gap that starts a new scene")
    p.add_argument("--odom-max-gap-s", type=float, default=0.5, metavar="S",
                   help="odometry gap not interpolated across (frames in it are dropped, a new scene starts)")
    p.add_argument("--implicit-offsets", type=_ints, default=(0, 2, 4, 6, 8, 10), metavar="0,2,..",
                   help="implicit-supervision window offsets in labelled frames (default 0,2,4,6,8,10)")
    p.add_argument("--pseudolabel-window", type=_ints, default=(5, 30), metavar="B,A",
                   help="pseudolabel window: B labelled frames before t0 and A after (default 5,30)")
    p.add_argument("--allow-intrinsics-change", action="store_true", help="accept CameraInfo that changes mid-bag")
    p.add_argument("--allow-unlabelled", action="store_true", help="accept bags without the fv_semantic topic")
    p.add_argument("--grid", choices=("paper", "lite"), help="grid of bev_gt/ (default: that of the bag's BEV GT)")
    p.add_argument("--T-base-cam", metavar="'x y z roll pitch yaw'",
                   help="camera extrinsics base->optical (m, rad) instead of /tf_static")
    p.add_argument("--intrinsics", choices=("P", "K"), default="P", help="CameraInfo matrix to use (default P, rectified)")
    p.add_argument("--png-compression", type=int, default=1, metavar="L", help="PNG zlib level 0..9 (default 1)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing OUT")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    from skyeye_core.data import ExtractConfig, WindowConfig, parse_shard
    from skyeye_core.errors import InputError
    from skyeye_ros.extract import extract, merge

    if args.merge:
        if args.shard:
            raise InputError("--merge and --shard exclude each other")
        merge(args.out, args.bags or None, overwrite=args.overwrite)
        return 0
    if not args.bags:
        raise InputError("no BAG given; expected one or more bags (or --merge)")
    if len(args.pseudolabel_window) != 2:
        raise InputError(f"--pseudolabel-window: expected two integers B,A, got {args.pseudolabel_window}")
    T = None
    if args.T_base_cam:
        import numpy as np

        from skyeye_core.geometry import make_T, rpy_to_R

        try:
            x, y, z, r, p, yw = (float(v) for v in args.T_base_cam.replace(",", " ").split())
        except ValueError:
            raise InputError(f"--T-base-cam {args.T_base_cam!r}: expected six numbers 'x y z roll pitch yaw'") from None
        T = make_T(rpy_to_R(r, p, yw), np.array([x, y, z]))
    if args.workers < 1:
        raise InputError(f"--workers {args.workers}: expected >= 1")
    try:
        cfg = ExtractConfig(
            size_wh=args.size, every=args.every, label_tolerance_ms=args.label_tolerance_ms,
            gt_tolerance_ms=args.gt_tolerance_ms, scene_gap_s=args.scene_gap_s, odom_max_gap_s=args.odom_max_gap_s,
            allow_intrinsics_change=args.allow_intrinsics_change, require_labels=not args.allow_unlabelled,
            png_compression=args.png_compression,
            windows=WindowConfig(args.implicit_offsets, *args.pseudolabel_window),
        )
    except ValueError as exc:
        raise InputError(f"bad option: {exc}") from None
    extract(args.bags, args.out, topics=args.topics, config=cfg, shard=parse_shard(args.shard) if args.shard else None,
            workers=args.workers, overwrite=args.overwrite, grid=args.grid, T_base_cam=T, intrinsics_from=args.intrinsics,
            progress=not args.no_progress)
    return 0
