"""``skyeye info BAG [BAG...] [--topics YAML] [--json]``: what a bag holds."""

from __future__ import annotations

NAME = "info"
HELP = "show the topics of a bag (type, count, rate, stamps), image size and which topic-map roles it has"


def add_arguments(parser) -> None:
    parser.add_argument("bags", nargs="+", metavar="BAG", help="rosbag2 directory, .mcap/.db3 file or ROS 1 .bag")
    parser.add_argument("--topics", metavar="YAML", default=None,
                        help="topic map (default msg_configs/topics_default.yaml)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")


def _fmt_stamp(ns) -> str:
    return "-" if ns is None else f"{ns / 1e9:.3f}"


def format_table(info: dict) -> str:
    """Human-readable text of a :func:`skyeye_ros.bag.bag_info` result."""
    lines = [f"bag(s): {', '.join(info['bags'])}",
             f"duration: {info['duration_s']:.3f} s, {info['message_count']} messages"]
    rows = [("topic", "type", "count", "rate_hz", "first_stamp_s", "last_stamp_s")]
    for name, t in info["topics"].items():
        rate = "-" if t["rate_hz"] is None else f"{t['rate_hz']:.2f}"
        first = _fmt_stamp(t["first_stamp_ns"]) + ("" if t["stamp_source"] != "log" else " (log)")
        rows.append((name, t["type"], str(t["count"]), rate, first, _fmt_stamp(t["last_stamp_ns"])))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for r in rows:
        lines.append("  ".join(c.ljust(w) if i < 2 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))).rstrip())
    for name, t in info.get("unreadable_topics", {}).items():
        lines.append(f"unreadable topic {name} ({t['type']}, {t['count']} messages): {t['reason']}")
    if info.get("damage"):
        lines.append(f"damaged: {info['damage']}")
    img = info.get("image")
    if img:
        lines.append(f"image: {img['topic']} {img['width']}x{img['height']} {img['encoding']}")
    else:
        lines.append("image: none (no image or image_compressed role present)")
    lines.append("roles:")
    for role, topic in info["roles"].items():
        lines.append(f"  {role:<17} {topic if topic else 'missing'}")
    return "\n".join(lines)


def run(args) -> int:
    import json

    from skyeye_ros.bag import bag_info

    info = bag_info(args.bags, args.topics)
    if args.json:
        print(json.dumps(info))
    else:
        print(format_table(info))
    return 0
