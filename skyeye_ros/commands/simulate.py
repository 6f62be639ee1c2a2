"""``skyeye simulate --out BAG --frames N --size WxH --seed S``: record a synthetic drive as a rosbag2 bag."""

from __future__ import annotations

import re

NAME = "simulate"
HELP = "render a drive through the seeded synthetic town and record every SkyEye topic into a rosbag2 bag"


def parse_size(text: str) -> tuple[int, int]:
    """``"704x192"`` -> (704, 192); ValueError naming the argument otherwise."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", str(text))
    if not m:
        raise ValueError(f"--size: expected WxH (e.g. 704x192), got {text!r}")
    return int(m.group(1)), int(m.group(2))


def add_arguments(parser) -> None:
    parser.add_argument("--out", required=True, metavar="BAG", help="bag directory to create")
    parser.add_argument("--frames", required=True, type=int, metavar="N", help="number of frames (10 Hz)")
    parser.add_argument("--size", default="704x192", metavar="WxH", help="image size (default 704x192)")
    parser.add_argument("--seed", default=0, type=int, metavar="S", help="town seed (default 0)")
    parser.add_argument("--pitch-deg", default=0.0, type=float, metavar="P", help="camera pitch, positive = down")
    parser.add_argument("--compressed", action="store_true", help="record the image as CompressedImage (jpeg)")
    parser.add_argument("--jpeg-quality", default=90, type=int, metavar="Q", help="jpeg quality with --compressed")
    parser.add_argument("--depth-format", default="32FC1", choices=("32FC1", "16UC1"),
                        help="depth GT as float metres (32FC1) or uint16 millimetres (16UC1)")
    parser.add_argument("--topics", default=None, metavar="YAML", help="topic map (default msg_configs/topics_default.yaml)")
    parser.add_argument("--config", default=None, metavar="YAML", help="SimConfig overrides (town, population, render, drive)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing bag at --out")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    import json

    from skyeye_core.config import ConfigError, load_config
    from skyeye_core.errors import InputError
    from skyeye_core.sim import SimConfig
    from skyeye_ros.sim_record import simulate

    size = parse_size(args.size)
    if args.frames <= 0:
        raise InputError(f"--frames: expected a positive number of frames, got {args.frames}")
    if args.seed < 0:
        raise InputError(f"--seed: expected a non-negative integer, got {args.seed}")
    if not 1 <= args.jpeg_quality <= 100:
        raise InputError(f"--jpeg-quality: expected 1..100, got {args.jpeg_quality}")
    config = None
    if args.config:
        try:
            config = load_config(SimConfig, args.config)
        except ConfigError as exc:
            raise InputError(str(exc)) from None
    summary = simulate(args.out, args.frames, size, args.seed, pitch_deg=args.pitch_deg, compressed=args.compressed,
                       depth_format=args.depth_format, overwrite=args.overwrite, config=config, topic_map=args.topics,
                       jpeg_quality=args.jpeg_quality, progress=not args.quiet)
    print(json.dumps({k: summary[k] for k in ("path", "frames", "image_wh", "frames_per_s", "topics")}))
    return 0
