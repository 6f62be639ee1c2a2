"""``skyeye export``: checkpoint (or a random-init profile) -> ONNX model with metadata."""

from __future__ import annotations

from ._args import size_wh

NAME = "export"
HELP = "export a checkpoint (or --random-init --profile P) to an ONNX model for the node and replay"


def add_arguments(p) -> None:
    p.add_argument("checkpoint", nargs="?", metavar="CHECKPOINT", help="BEV model checkpoint file (skyeye_core.model.checkpoint format)")
    p.add_argument("--random-init", action="store_true", help="export an untrained network of --profile")
    p.add_argument("--profile", metavar="P", help="profile name (paper, lite) or YAML; needed with --random-init")
    p.add_argument("--out", required=True, metavar="model.onnx", help="ONNX file to write")
    p.add_argument("--size", type=size_wh, metavar="WxH", help="example input size (default: the profile's; "
                   "the graph accepts any H, W)")
    p.add_argument("--with-logits", action="store_true", help="add the bev_logits output")
    p.add_argument("--seed", type=int, metavar="S", help="weight seed of --random-init (default 0)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out")


def run(args) -> int:
    from pathlib import Path

    from skyeye_core.errors import InputError
    from skyeye_core.export.onnx_export import export

    if args.seed is not None and not args.random_init:
        raise InputError("--seed: only used with --random-init (a checkpoint's weights are exported as they are)")
    out = Path(args.out)
    if out.exists() and not args.overwrite:
        raise InputError(f"--out {out}: exists (use --overwrite)")
    path = export(args.checkpoint, out, profile=args.profile, image_wh=args.size, with_logits=args.with_logits,
                  random_init=args.random_init, **({} if args.seed is None else {"seed": args.seed}))
    print(f"wrote {path}")
    return 0
