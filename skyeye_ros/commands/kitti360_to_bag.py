"""``skyeye kitti360-to-bag ROOT --sequence SEQ --out BAG``: a KITTI-360 sequence as a rosbag2 bag."""

from __future__ import annotations

from ._args import size_wh

NAME = "kitti360-to-bag"
HELP = "convert one KITTI-360 sequence (rectified image_00, poses, semantics, BEV GT) into a SkyEye rosbag2 bag"


def add_arguments(parser) -> None:
    parser.add_argument("root", metavar="ROOT", help="KITTI-360 root (calibration/, data_2d_raw/, data_poses/, ...)")
    parser.add_argument("--sequence", required=True, metavar="SEQ", help="e.g. 2013_05_28_drive_0000_sync")
    parser.add_argument("--out", required=True, metavar="BAG", help="bag directory to create")
    parser.add_argument("--frames", default=None, metavar="A:B", help="image frames A (inclusive) to B (exclusive)")
    parser.add_argument("--size", default=None, type=size_wh, metavar="WxH",
                        help="output image size (default: S_rect_00, 1408x376); CameraInfo is scaled with it")
    parser.add_argument("--compressed", action="store_true", help="write the image as CompressedImage (jpeg)")
    parser.add_argument("--jpeg-quality", default=90, type=int, metavar="Q", help="jpeg quality with --compressed")
    parser.add_argument("--no-interpolate", action="store_true",
                        help="drop frames without a poses.txt line instead of SLERP-interpolating them")
    parser.add_argument("--bev-gt", default=None, metavar="DIR",
                        help="KITTI-360 BEV release (bev_msk/bev_ortho/<seq>;<frame>.png) -> /bev/ground_truth")
    parser.add_argument("--camera-height-m", default=1.55, type=float, metavar="M",
                        help="camera height above the road; base_link is placed on the road (default 1.55)")
    parser.add_argument("--topics", default=None, metavar="YAML", help="topic map (default msg_configs/kitti360.yaml)")
    parser.add_argument("--workers", default=2, type=int, metavar="N", help="decoding threads (default 2)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing bag at --out")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    import json
    import sys

    from skyeye_core.errors import InputError
    from skyeye_ros.kitti360 import kitti360_to_bag

    if args.workers < 1:
        raise InputError(f"--workers {args.workers}: expected >= 1")
    summary = kitti360_to_bag(args.root, args.sequence, args.out, frames=args.frames, size_wh=args.size,
                              compressed=args.compressed, interpolate=not args.no_interpolate, bev_gt=args.bev_gt,
                              overwrite=args.overwrite, camera_height_m=args.camera_height_m,
                              jpeg_quality=args.jpeg_quality, topics=args.topics, workers=args.workers,
                              progress=not args.quiet, log=lambda m: print(m, file=sys.stderr))
    keys = ("path", "sequence", "image_frames", "written", "posed", "interpolated", "dropped_no_pose",
            "dropped_outside_posed_range", "labelled", "bev_gt", "image_wh", "cross_check", "frames_per_s", "topics")
    print(json.dumps({k: summary[k] for k in keys}))
    return 0
