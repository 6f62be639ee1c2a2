"""``skyeye predict-depth``: write depth_pred/*.npy (float16 metres) for every frame of an extract."""

from __future__ import annotations

NAME = "predict-depth"
HELP = "predict metric depth for every frame of an extract (depth_pred/NNNNNN.npy, float16 metres)"


def add_arguments(p) -> None:
    p.add_argument("extract", metavar="DIR", help="extract directory")
    p.add_argument("--checkpoint", default=None, metavar="CKPT",
                   help="depth checkpoint (skyeye train-depth); default: the shipped models/depth_lite.pt")
    p.add_argument("--batch-size", type=int, default=8, metavar="N")
    p.add_argument("--threads", type=int, metavar="N", help="torch threads")
    p.add_argument("--overwrite", action="store_true", help="replace existing predictions (also of another checkpoint)")
    p.add_argument("--snap-edges-px", type=int, default=None, metavar="PX",
                   help="outline pixels of vertical classes (FV label) within PX of the edge take their object's "
                        "interior depth (0 = off; default 4; docs/extract_depth.md \"Object edges\")")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    from skyeye_core.depth.predict import SNAP_EDGES_PX, predict_depth

    predict_depth(args.extract, args.checkpoint, batch_size=args.batch_size, overwrite=args.overwrite,
                  num_threads=args.threads, progress=not args.no_progress, snap_edges_px=SNAP_EDGES_PX if args.snap_edges_px is None else args.snap_edges_px)
    return 0
