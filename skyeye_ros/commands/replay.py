"""``skyeye replay BAG --model MODEL.onnx --out OUT``: replay a bag through a model, score it, draw it."""

NAME = "replay"
HELP = "replay a bag through a SkyEye model (or the live node): bev.mcap, metrics, pictures, index.html"


def add_arguments(parser) -> None:
    parser.add_argument("bag", nargs="+", help="rosbag2 directory or file (several are read as one stream)")
    parser.add_argument("--model", required=True, help="exported SkyEye .onnx")
    parser.add_argument("--out", required=True, help="output directory (refused if it exists, unless --overwrite)")
    parser.add_argument("--through-node", action="store_true",
                        help="play the bag into a live skyeye_bev_node over DDS at the recorded rate and record it")
    parser.add_argument("--every", type=int, default=10, help="a picture for every N-th frame (default 10)")
    parser.add_argument("--compare", default=None, help="a second .onnx on the same grid: comparison maps and row")
    parser.add_argument("--overwrite", action="store_true", help="replace OUT when the new report is complete")
    parser.add_argument("--topics", default=None, help="topic map YAML (default msg_configs/topics_default.yaml)")
    parser.add_argument("--params", default=None,
                        help="node parameter YAML (default msg_configs/skyeye_bev.yaml): threshold, costs, frame")
    parser.add_argument("--video", choices=("gif", "mp4", "none"), default="gif",
                        help="replay video: gif (plays in browsers, default), mp4 (mp4v), none")
    parser.add_argument("--threads", type=int, default=0, help="ONNX Runtime threads (0 = its default)")
    parser.add_argument("--node-timeout", type=float, default=60.0,
                        help="seconds to wait for the node to subscribe and to answer its first frame (default 60)")
    parser.add_argument("--max-frames", type=int, default=None, help="replay only the first N camera frames")
    parser.add_argument("--rate", type=float, default=1.0, help="playback speed factor through the node (default 1)")
    parser.add_argument("--fuse", action="store_true",
                        help="fuse the frames with the bag's odometry: bev/fused_map + bev/fused_costmap in the bag, "
                             "a 'fused' section (mIoU on observed cells, near/far vs single frame) in metrics.json")
    parser.add_argument("--fusion-config", default=None, help="FusionConfig YAML for --fuse (docs/fusion.md)")


def run(args) -> int:
    from skyeye_ros.replay import replay

    res = replay(args.bag if len(args.bag) > 1 else args.bag[0], args.model, args.out,
                 through_node=args.through_node, every=args.every, compare=args.compare, overwrite=args.overwrite,
                 topics=args.topics, params_file=args.params, video=args.video, num_threads=args.threads,
                 node_timeout_s=args.node_timeout, rate=args.rate, max_frames=args.max_frames,
                 fuse=args.fuse, fusion_config=args.fusion_config)
    print_summary(res)
    return 0


def print_summary(res) -> None:
    """The mIoU table (metrics.md) or why there is none, then where the report is."""
    m = res.metrics
    md = res.out / "metrics.md"
    if md.is_file():
        print(md.read_text().rstrip())
    else:
        print(f"no metrics: {m['replay'].get('note', '')}")
    lat = m["latency_ms"]
    r = m["replay"]
    line = f"replay: {r['frames_replayed']} frames in {res.wall_s:.1f} s"
    if lat["p50"] is not None:
        line += f"; latency p50 {lat['p50']:.1f} ms, p95 {lat['p95']:.1f} ms"
    if r["through_node"]:
        line += f"; node dropped {r['dropped']} of {r['published']}"
    print(line)
    print(f"report: {res.index_html.resolve()}")
