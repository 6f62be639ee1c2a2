"""``skyeye simulate --out BAG --frames N --size WxH --seed S``: record a synthetic drive as a rosbag2 bag."""

from __future__ import annotations

import inspect

from ._args import size_wh

NAME = "simulate"
HELP = "render a drive through the seeded synthetic town and record every SkyEye topic into a rosbag2 bag"


def _defaults() -> dict:
    """Defaults of the library function (``skyeye_ros.sim_record.record_drive``), shown in --help."""
    from skyeye_ros.sim_record import record_drive

    return {k: p.default for k, p in inspect.signature(record_drive).parameters.items()
            if p.default is not inspect.Parameter.empty}


def add_arguments(parser) -> None:
    from skyeye_core.sim.config import DriveConfig

    d = _defaults()
    parser.add_argument("--out", required=True, metavar="BAG", help="bag directory to create")
    parser.add_argument("--frames", required=True, type=int, metavar="N",
                        help=f"number of frames (at drive.rate_hz of the SimConfig, default {DriveConfig.rate_hz:g} Hz)")
    parser.add_argument("--size", default="704x192", metavar="WxH", help="image size (default 704x192)")
    parser.add_argument("--seed", default=0, type=int, metavar="S", help="town seed (default 0)")
    parser.add_argument("--pitch-deg", type=float, metavar="P",
                        help=f"camera pitch, positive = down (default {d['pitch_deg']:g})")
    parser.add_argument("--tf-pitch-error-deg", type=float, metavar="E",
                        help="record /tf_static with the camera pitch off by E degrees (positive = further down) from "
                        "the --pitch-deg the images are rendered with: a miscalibrated camera (default 0)")
    parser.add_argument("--compressed", action="store_true", help="record the image as CompressedImage (jpeg)")
    parser.add_argument("--jpeg-quality", type=int, metavar="Q",
                        help=f"jpeg quality with --compressed (default {d['jpeg_quality']})")
    parser.add_argument("--depth-format", choices=("32FC1", "16UC1"),
                        help="depth GT as float metres (32FC1) or uint16 millimetres (16UC1) "
                        f"(default {d['depth_format']})")
    parser.add_argument("--topics", default=None, metavar="YAML", help="topic map (default msg_configs/topics_default.yaml)")
    parser.add_argument("--config", default=None, metavar="YAML", help="SimConfig overrides (town, population, render, drive)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing bag at --out")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    import argparse
    import json

    from skyeye_core.config import ConfigError, load_config
    from skyeye_core.errors import InputError
    from skyeye_core.sim import SimConfig
    from skyeye_ros.sim_record import simulate

    try:
        size = size_wh(args.size)
    except argparse.ArgumentTypeError as exc:
        raise InputError(f"--size: {exc}") from None
    if args.frames <= 0:
        raise InputError(f"--frames: expected a positive number of frames, got {args.frames}")
    if args.seed < 0:
        raise InputError(f"--seed: expected a non-negative integer, got {args.seed}")
    if args.jpeg_quality is not None and not args.compressed:
        raise InputError("--jpeg-quality: only used with --compressed (the raw image is lossless)")
    if args.jpeg_quality is not None and not 1 <= args.jpeg_quality <= 100:
        raise InputError(f"--jpeg-quality: expected 1..100, got {args.jpeg_quality}")
    config = None
    if args.config:
        try:
            config = load_config(SimConfig, args.config)
        except ConfigError as exc:
            raise InputError(str(exc)) from None
    given = {k: v for k, v in (("pitch_deg", args.pitch_deg), ("jpeg_quality", args.jpeg_quality),
                               ("depth_format", args.depth_format), ("tf_pitch_error_deg", args.tf_pitch_error_deg))
             if v is not None}
    summary = simulate(args.out, args.frames, size, args.seed, compressed=args.compressed, overwrite=args.overwrite,
                       config=config, topic_map=args.topics, progress=not args.quiet, **given)
    print(json.dumps({k: summary[k] for k in ("path", "frames", "image_wh", "frames_per_s", "topics")}))
    return 0
