"""``skyeye extract``: bags -> extract directory (frames, poses, FV labels, windows).

Settings live in :class:`skyeye_core.data.ExtractConfig` (``--config YAML``, nested ``windows:``
section); the flags below override single fields and take their defaults from the dataclass.
"""

from __future__ import annotations

from skyeye_core.data import ExtractConfig, WindowConfig

from ._args import size_wh

NAME = "extract"
HELP = "extract frames, odometry poses, FV labels and training windows from bags into an extract directory"

_C, _W = ExtractConfig, WindowConfig


def _ints(text: str) -> tuple[int, ...]:
    import argparse

    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None


def _library_default(name: str):
    """Default of a keyword of :func:`skyeye_ros.extract.extract` (not a setting of ExtractConfig)."""
    import inspect

    from skyeye_ros.extract import extract

    return inspect.signature(extract).parameters[name].default


def _csv(values) -> str:
    return ",".join(str(v) for v in values)


def add_arguments(p) -> None:
    p.add_argument("bags", nargs="*", metavar="BAG", help="rosbag2 directories, .mcap or ROS 1 .bag files "
                   "(with --merge: shard directories; default: every OUT.shard-I-of-N)")
    p.add_argument("--out", required=True, metavar="DIR", help="extract directory to write")
    p.add_argument("--config", metavar="YAML", help="ExtractConfig YAML (unknown keys are an error); the flags "
                   "below override its fields")
    p.add_argument("--topics", metavar="YAML", help="topic map (default msg_configs/topics_default.yaml)")
    p.add_argument("--size", type=size_wh, metavar="WxH", help="output image size (default: as recorded)")
    p.add_argument("--every", type=int, metavar="N", help=f"keep every N-th frame of each scene (default {_C.every})")
    p.add_argument("--shard", metavar="i/n", help="write only shard i of n (0-based); merge with --merge")
    p.add_argument("--workers", type=int, metavar="K",
                   help=f"threads decoding/encoding frames (default {_library_default('workers')})")
    p.add_argument("--merge", action="store_true", help="merge the shards OUT.shard-I-of-N into OUT")
    p.add_argument("--label-tolerance-ms", type=float, metavar="MS",
                   help=f"match FV labels to the nearest image within MS (default {_C.label_tolerance_ms}: "
                   "exact header stamp)")
    p.add_argument("--gt-tolerance-ms", type=float, metavar="MS",
                   help=f"the same for depth/BEV GT (default {_C.gt_tolerance_ms})")
    p.add_argument("--scene-gap-s", type=float, metavar="S",
                   help=f"image gap that starts a new scene (default {_C.scene_gap_s})")
    p.add_argument("--odom-max-gap-s", type=float, metavar="S",
                   help="odometry gap not interpolated across (frames in it are dropped, a new scene starts; "
                   f"default {_C.odom_max_gap_s})")
    p.add_argument("--implicit-offsets", type=_ints, metavar="0,2,..",
                   help="implicit-supervision window offsets in labelled frames "
                   f"(default {_csv(_W.implicit_offsets)})")
    p.add_argument("--pseudolabel-window", type=_ints, metavar="B,A",
                   help="pseudolabel window: B labelled frames before t0 and A after, written to windows.json, "
                   "which skyeye pseudolabel reads (default "
                   f"{_W.pseudolabel_before},{_W.pseudolabel_after})")
    p.add_argument("--allow-intrinsics-change", action="store_true", default=None,
                   help="accept CameraInfo that changes mid-bag")
    p.add_argument("--allow-unlabelled", action="store_true", default=None,
                   help="accept bags without the fv_semantic topic")
    p.add_argument("--grid", choices=("paper", "lite"), help="grid of bev_gt/ (default: that of the bag's BEV GT)")
    p.add_argument("--T-base-cam", metavar="'x y z roll pitch yaw'",
                   help="camera extrinsics base->optical (m, rad) instead of /tf_static")
    p.add_argument("--intrinsics", choices=("P", "K"),
                   help=f"CameraInfo matrix to use (default {_C.intrinsics_from}: P is the rectified one)")
    p.add_argument("--png-compression", type=int, metavar="L",
                   help=f"PNG zlib level 0..9 (default {_C.png_compression})")
    p.add_argument("--overwrite", action="store_true", help="replace an existing OUT")
    p.add_argument("--no-progress", action="store_true", help="no progress output")


def config_from_args(args) -> ExtractConfig:
    """``--config`` (or the defaults) with the flags that were given applied on top."""
    from skyeye_core.config import ConfigError, load_config, replace_config
    from skyeye_core.errors import InputError

    over: dict = {}
    for flag, key in (("size", "size_wh"), ("every", "every"), ("label_tolerance_ms", "label_tolerance_ms"),
                      ("gt_tolerance_ms", "gt_tolerance_ms"), ("scene_gap_s", "scene_gap_s"),
                      ("odom_max_gap_s", "odom_max_gap_s"), ("allow_intrinsics_change", "allow_intrinsics_change"),
                      ("png_compression", "png_compression"), ("grid", "grid"), ("intrinsics", "intrinsics_from")):
        if getattr(args, flag) is not None:
            over[key] = getattr(args, flag)
    if args.allow_unlabelled:
        over["require_labels"] = False
    windows: dict = {}
    if args.implicit_offsets is not None:
        windows["implicit_offsets"] = args.implicit_offsets
    if args.pseudolabel_window is not None:
        if len(args.pseudolabel_window) != 2:
            raise InputError(f"--pseudolabel-window: expected two integers B,A, got {_csv(args.pseudolabel_window)}")
        windows["pseudolabel_before"], windows["pseudolabel_after"] = args.pseudolabel_window
    if windows:
        over["windows"] = windows
    try:
        cfg = load_config(ExtractConfig, args.config) if args.config else ExtractConfig()
        return replace_config(cfg, over, "extract option") if over else cfg
    except ConfigError as exc:
        raise InputError(str(exc)) from None


def run(args) -> int:
    from skyeye_core.data import parse_shard
    from skyeye_core.errors import InputError
    from skyeye_ros.extract import extract, merge

    if args.merge:
        if args.shard:
            raise InputError("--merge and --shard exclude each other")
        merge(args.out, args.bags or None, overwrite=args.overwrite)
        return 0
    if not args.bags:
        raise InputError("no BAG given; expected one or more bags (or --merge)")
    cfg = config_from_args(args)
    T = None
    if args.T_base_cam:
        import numpy as np

        from skyeye_core.geometry import make_T, rpy_to_R

        try:
            x, y, z, r, p, yw = (float(v) for v in args.T_base_cam.replace(",", " ").split())
        except ValueError:
            raise InputError(f"--T-base-cam {args.T_base_cam!r}: expected six numbers 'x y z roll pitch yaw'") from None
        T = make_T(rpy_to_R(r, p, yw), np.array([x, y, z]))
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers {args.workers}: expected >= 1")
    extract(args.bags, args.out, topics=args.topics, config=cfg, shard=parse_shard(args.shard) if args.shard else None,
            overwrite=args.overwrite, T_base_cam=T, progress=not args.no_progress,
            **({} if args.workers is None else {"workers": args.workers}))
    return 0
