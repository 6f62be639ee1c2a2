"""``skyeye export``: checkpoint (or a random-init profile) -> ONNX model with metadata."""

from __future__ import annotations

from ._args import size_wh

NAME = "export"
HELP = ("export a checkpoint (or --random-init --profile P) to an ONNX model for the node and replay; --int8 "
        "--calibrate DIR quantizes it (or an existing fp32 file given with --from-onnx)")


def add_arguments(p) -> None:
    p.add_argument("checkpoint", nargs="?", metavar="CHECKPOINT", help="BEV model checkpoint file (skyeye_core.model.checkpoint format)")
    p.add_argument("--int8", action="store_true", help="write an int8 model (ONNX Runtime static QDQ quantization; "
                   "intrinsics and geometry stay fp32); needs --calibrate")
    p.add_argument("--calibrate", metavar="EXTRACT_DIR", help="extract whose rgb/ frames calibrate the int8 ranges")
    p.add_argument("--calib-frames", type=int, metavar="N", help="calibration frames, evenly spaced over the extract "
                   "(default 32)")
    p.add_argument("--int8-conv3d", action="store_true", help="with --int8: quantize the 3-D convs too (default "
                   "fp32: 8 bits lose the heavy-tailed voxel features; see docs/int8.md)")
    p.add_argument("--int8-ops", metavar="OP,OP", help="with --int8: op types to quantize (default Conv,MatMul,Gemm; "
                   "geometry, logits head and, without --int8-conv3d, 3-D convs stay fp32 anyway)")
    p.add_argument("--from-onnx", metavar="model.onnx", help="with --int8: quantize this fp32 export instead of "
                   "exporting a checkpoint")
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
    if args.int8 or args.calibrate or args.from_onnx or args.calib_frames is not None or args.int8_conv3d \
            or args.int8_ops:
        return _run_int8(args, out)
    path = export(args.checkpoint, out, profile=args.profile, image_wh=args.size, with_logits=args.with_logits,
                  random_init=args.random_init, **({} if args.seed is None else {"seed": args.seed}))
    print(f"wrote {path}")
    return 0


def _run_int8(args, out) -> int:
    """``--int8``: quantize (a fresh export of CHECKPOINT / --random-init, or --from-onnx FILE)."""
    from skyeye_core.errors import InputError
    from skyeye_core.export.quantize import (
        DEFAULT_CALIB_FRAMES,
        DEFAULT_OP_TYPES,
        export_int8,
        quantize_onnx,
        report_path_for,
    )

    if not args.int8:
        raise InputError("--calibrate / --calib-frames / --from-onnx / --int8-conv3d / --int8-ops: only used with --int8")
    if not args.calibrate:
        raise InputError("--int8: needs --calibrate EXTRACT_DIR (frames that calibrate the activation ranges)")
    n = DEFAULT_CALIB_FRAMES if args.calib_frames is None else args.calib_frames
    if n < 1:
        raise InputError(f"--calib-frames {n}: expected >= 1")
    ops = DEFAULT_OP_TYPES
    if args.int8_ops:
        ops = tuple(o.strip() for o in args.int8_ops.split(",") if o.strip())
        if not ops:
            raise InputError(f"--int8-ops {args.int8_ops!r}: expected op types such as Conv,MatMul")
    kw = {"calib_frames": n, "keep_conv3d_fp32": not args.int8_conv3d, "op_types": ops}
    if args.from_onnx:
        if args.checkpoint or args.random_init:
            raise InputError("--from-onnx: give either CHECKPOINT / --random-init or --from-onnx FILE, not both")
        if args.size or args.with_logits or args.profile:
            raise InputError("--from-onnx: --size, --with-logits and --profile belong to a checkpoint export "
                             "(the fp32 file already fixes them)")
        report = quantize_onnx(args.from_onnx, out, args.calibrate, **kw)
    else:
        report = export_int8(args.checkpoint, out, args.calibrate, profile=args.profile, image_wh=args.size,
                             with_logits=args.with_logits, random_init=args.random_init, **kw,
                             **({} if args.seed is None else {"seed": args.seed}))
    done = ", ".join(f"{k} {v}" for k, v in report["quantized_op_types"].items()) or "none"
    kept = ", ".join(f"{k} {v}" for k, v in report["fp32_op_types"].items()) or "none"
    q = report["quantization"]
    print(f"int8: quantized {done}; fp32 kept: {kept} ({len(report['fp32_geometry_nodes'])} geometry nodes); "
          f"calibrated on {q['frames']} frames of {q['calibration_extract']}")
    print(f"wrote {out} and {report_path_for(out)}")
    return 0
