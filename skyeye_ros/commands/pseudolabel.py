"""``skyeye pseudolabel DIR [--depth pred|gt|geometric|fused] [--config YAML] [--workers K] [--shard i/n]``."""

from __future__ import annotations

NAME = "pseudolabel"
HELP = ("lift FV labels with depth over a window of frames into BEV pseudolabels (DIR/pseudolabels/) "
        "and score them against bev_gt/ (report.json)")


def add_arguments(parser) -> None:
    from skyeye_core.pseudolabels.config import DEPTH_SOURCES, PseudolabelConfig

    default = PseudolabelConfig().depth
    parser.add_argument("extract", metavar="DIR", help="extract directory (skyeye extract; its windows.json sets the "
                        "window: skyeye extract --pseudolabel-window B,A)")
    parser.add_argument("--depth", choices=DEPTH_SOURCES, default=None,
                        help="depth source: pred = depth_pred/ (skyeye predict-depth), gt = depth_gt/, geometric = "
                             "ground plane + stixels from the FV label and /tf_static extrinsics (no network), "
                             "fused = network where it agrees with the geometry, geometry elsewhere "
                             f"(default: the config's depth, {default!r} in the shipped profile)")
    parser.add_argument("--config", metavar="YAML", default=None,
                        help="pseudolabel parameters (default skyeye_core/profiles/pseudolabels.yaml values)")
    parser.add_argument("--workers", type=int, default=1, metavar="K", help="worker processes (default 1)")
    parser.add_argument("--shard", default=None, metavar="i/n", help="process only block i of n of the frames")
    parser.add_argument("--out", default=None, metavar="OUT", help="output directory (default DIR/pseudolabels)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace pseudolabels made with other parameters (default: refuse; same parameters resume)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def format_summary(report: dict) -> str:
    """A few lines for the terminal."""
    q, f, t = report["quality"], report["frames"], report["timing"]
    lines = [f"pseudolabels ({report.get('depth_source', '?')} depth): {f['written']} written, {f['resumed']} "
             f"resumed, {f['skipped_missing_depth']} skipped (no depth) -> {report['path']}"]
    if f.get("missing_depth_hint"):
        lines.append("  " + f["missing_depth_hint"])
    if f.get("geometry_rejected_hint"):
        lines.append("  warning: " + f["geometry_rejected_hint"])
    if report.get("extrinsics_check", {}).get("hint"):
        lines.append("  warning: " + report["extrinsics_check"]["hint"])
    if q["evaluated_frames"]:
        ious = "  ".join(f"{k} {v:.1f}" for k, v in q["iou"].items())
        lines.append(f"IoU vs bev_gt ({q['evaluated_frames']} frames): {ious}  | mIoU {q['miou']:.1f}  "
                     f"coverage {q['coverage'] * 100:.1f} %")
    else:
        lines.append("no bev_gt/ in this extract: quality not measured")
    w = t["window_plus_lift_s"]
    if w["mean"] is not None:
        lines.append(f"time per window {w['mean']:.3f} s (mean), {w['max']:.3f} s (max); wall {t['wall_s']:.1f} s")
    return "\n".join(lines)


def run(args) -> int:
    from skyeye_core.pseudolabels.runner import pseudolabel

    report = pseudolabel(args.extract, depth=args.depth, config=args.config, workers=args.workers, shard=args.shard,
                         out_dir=args.out, overwrite=args.overwrite, progress=not args.quiet)
    print(format_summary(report))
    return 0
