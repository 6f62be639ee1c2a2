"""``skyeye demo [BAG]``: show the sample drive (what ``make demo`` runs)."""

NAME = "demo"
HELP = "show the sample drive: topics, frame count, class histograms, contact sheet"


def add_arguments(parser) -> None:
    parser.add_argument("bag", nargs="?", default=None, help="a bag to show instead of bags/sample_drive")


def run(args) -> int:
    from skyeye_ros.demo import demo

    demo(args.bag)
    return 0
