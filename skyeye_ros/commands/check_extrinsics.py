"""``skyeye check-extrinsics``: the road plane of an extract's depth against its T_base_cam (a calibration check)."""

from __future__ import annotations

NAME = "check-extrinsics"
HELP = ("fit the road plane of depth_pred/ (or depth_gt/) and compare it with the extrinsics' ground plane: "
        "pitch / roll / height corrections and the corrected --T-base-cam")


def add_arguments(p) -> None:
    p.add_argument("extract", metavar="DIR", help="extract directory with fv_semantic/ and depth_pred/ (skyeye predict-depth)")
    p.add_argument("--depth", choices=("pred", "gt"), default="pred", help="depth to fit: pred = depth_pred/ (default), gt = depth_gt/")
    p.add_argument("--every", type=int, default=2, metavar="N", help="use every N-th labelled frame (default 2)")
    p.add_argument("--tolerance-deg", type=float, default=0.5, metavar="D",
                   help="tilt above which the extrinsics are reported wrong and the exit status is 3 (errors: 1; default 0.5)")
    p.add_argument("--json", default=None, metavar="OUT", help="also write the result as JSON")


def run(args) -> int:

    from skyeye_core.data.files import atomic_write_json
    from skyeye_core.depth.ground_fit import estimate_extract_ground
    from skyeye_core.errors import InputError

    if args.every < 1:
        raise InputError(f"--every {args.every}: expected >= 1")
    if not args.tolerance_deg > 0:
        raise InputError(f"--tolerance-deg {args.tolerance_deg}: expected > 0")
    est = estimate_extract_ground(args.extract, args.depth, every=args.every)
    if est is None:
        raise InputError(f"{args.extract}: no frame has 200 road points (every 2nd pixel) with depth in 3-40 m; the check needs road in view")
    out = {"extract": str(args.extract), "depth": args.depth, **est.to_dict()}
    out["wrong"] = bool(max(abs(est.pitch_deg), abs(est.roll_deg)) > args.tolerance_deg)
    print(f"{args.extract}: road plane of depth_{args.depth}/ over {est.frames_used} frames vs T_base_cam: "
          f"pitch {est.pitch_deg:+.2f} deg (spread {est.pitch_mad_deg:.2f}), roll {est.roll_deg:+.2f} deg "
          f"(spread {est.roll_mad_deg:.2f}), camera {est.height_m:.3f} m above the road (T_base_cam: "
          f"{est.recorded_height_m:.3f} m), plane rms {est.rms_m:.3f} m")
    if out["wrong"]:
        print(f"T_base_cam looks wrong (tilt > {args.tolerance_deg} deg): fix /tf_static or re-extract with "
              f"--T-base-cam '{est.T_base_cam_arg()}'")
    else:
        print(f"T_base_cam agrees with the road within {args.tolerance_deg} deg")
    if args.json:
        atomic_write_json(args.json, out)
    return 3 if out["wrong"] else 0
