"""``skyeye demo [BAG]``: the sample drive replayed through the shipped model and the live node (``make demo``);
``skyeye demo --train``: the whole pipeline from the bag at a small size (``make demo-train``)."""

NAME = "demo"
HELP = "replay the sample drive through models/skyeye_lite_int8.onnx and the live node; --train: the whole pipeline"


def add_arguments(parser) -> None:
    parser.add_argument("bag", nargs="?", default=None, help="a bag instead of bags/sample_drive")
    parser.add_argument("--model", default=None,
                        help="an .onnx instead of models/skyeye_lite_int8.onnx (e.g. the fp32 models/skyeye_lite.onnx)")
    parser.add_argument("--out", default=None, help="report directory (default runs/demo; replaced on every run)")
    parser.add_argument("--offline", action="store_true", help="run ONNX Runtime here instead of the live node")
    parser.add_argument("--every", type=int, default=10, help="a picture for every N-th frame (default 10)")
    parser.add_argument("--threads", type=int, default=0, help="ONNX Runtime threads (0 = its default)")
    parser.add_argument("--summary-only", action="store_true", help="only show what is in the bag")
    parser.add_argument("--train", action="store_true",
                        help="train a small model from the bag (extract, depth, pseudolabels, both stages, export) "
                             "and replay it, printing the time of each step (default output runs/demo-train)")


def run(args) -> int:
    from skyeye_ros.demo import demo, demo_train

    if args.train:
        return demo_train(args.bag, out=args.out)
    demo(args.bag, model=args.model, out=args.out, through_node=not args.offline, every=args.every,
         summary_only=args.summary_only, num_threads=args.threads)
    return 0
