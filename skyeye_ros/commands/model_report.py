"""``skyeye model-report``: parameters and GMACs of a model profile at an input size."""

from __future__ import annotations

from ._args import size_wh

NAME = "model-report"
HELP = "count parameters and MACs (torch flop counter) of a model profile at an input size"


def add_arguments(p) -> None:
    p.add_argument("--profile", required=True, metavar="P", help="profile name (paper, lite) or YAML file")
    p.add_argument("--size", type=size_wh, metavar="WxH", help="input size (default: the profile's image_wh)")
    p.add_argument("--with-fv", action="store_true", help="also count both heads (training forward)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")


def run(args) -> int:
    import json

    import torch

    from skyeye_core.model.report import model_report

    torch.set_num_threads(max(1, min(2, torch.get_num_threads())))
    rep = model_report(args.profile, args.size, with_fv=args.with_fv)
    if args.json:
        print(json.dumps(rep, sort_keys=True))
    else:
        w, h = rep["image_wh"]
        print(f"profile {rep['profile']} at {w}x{h}: {rep['params_m']:.2f} M params, {rep['gmac']:.2f} GMAC "
              f"(paper: {rep['paper']['params_m']} M, {rep['paper']['gmac']} GMAC at 1408x384)")
        print(f"voxels {rep['voxels']} (Z, Y, X = {tuple(rep['voxel_shape_zyx'])}), BEV {tuple(rep['bev_shape'])}")
        if "gmac_with_fv" in rep:
            print(f"with the FV head: {rep['gmac_with_fv']:.2f} GMAC")
    return 0
