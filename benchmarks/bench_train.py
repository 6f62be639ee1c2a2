"""Training throughput of both stages (samples/s), FLOPs per sample and the fraction of the
machine's measured conv throughput. Synthetic batches of the profile's shapes (no disk I/O),
or ``--extract DIR`` to include loading and augmentation from a real extract.

    flock /tmp/skyeye_heavy.lock .venv/bin/python benchmarks/bench_train.py --json benchmarks/results/train.json

Each configuration runs ``--warmup`` + ``--steps`` optimiser steps (median reported). The box is
shared, so besides wall time the process CPU time per sample is recorded: at 1 thread it is what
one idle core needs, and ``2 / cpu_s_per_sample`` bounds the rate of 2 idle cores. The JSON
records load average before and after, torch threads, precision and the per-stage numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from skyeye_core.model.config import default_intrinsics, load_profile
from skyeye_core.model.skyeye import SkyEyeNet
from skyeye_core.train.config import load_train_config
from skyeye_core.train.runtime import apply_channels_last, autocast, autocast_dtype, autocast_refine, resolve_precision
from skyeye_core.train.schedule import make_optimizer
from skyeye_core.train.steps import StageModel, stage_loss


def conv_throughput(dtype: torch.dtype | None, n: int = 4) -> dict:
    """GFLOP per CPU-second of a 3x3 Conv2d (64 ch, 96x176) and a 3x3x3 Conv3d (32 ch, lite voxels),
    forward, batch 2, channels-last (process CPU time, so a busy shared box does not distort it)."""
    out = {}
    dt = dtype or torch.float32
    specs = {
        "conv2d": (torch.nn.Conv2d(64, 64, 3, padding=1), torch.rand(2, 64, 96, 176), 2 * 2 * 64 * 64 * 9 * 96 * 176,
                   torch.channels_last),
        "conv3d": (torch.nn.Conv3d(32, 32, 3, padding=1), torch.rand(2, 32, 44, 17, 48),
                   2 * 2 * 32 * 32 * 27 * 44 * 17 * 48, torch.channels_last_3d),
    }
    for name, (conv, x, flops, fmt) in specs.items():
        conv = conv.to(memory_format=fmt)
        x = x.contiguous(memory_format=fmt)
        with torch.no_grad(), autocast(torch.device("cpu"), dtype):
            for _ in range(2):
                conv(x)
            t = time.process_time()
            for _ in range(n):
                conv(x)
            out[name] = flops / ((time.process_time() - t) / n) / 1e9
    out["dtype"] = str(dt).replace("torch.", "")
    return out


def synthetic_batch(stage: str, cfg, tcfg, b: int, image_wh, gen) -> dict:
    w, h = image_wh
    K = torch.tensor(default_intrinsics((w, h)), dtype=torch.float32).expand(b, 3, 3).contiguous()
    batch = {"image": torch.rand(b, 3, h, w, generator=gen), "K": K}
    if stage == "explicit":
        bev = torch.randint(0, 8, (b, *cfg.grid.bev_shape_zx), generator=gen)
        bev[:, : bev.shape[1] // 3] = 255
        batch["bev"] = bev
    else:
        s = tcfg.implicit_offsets_per_step or len(tcfg.implicit_weights)
        fh, fw = h // tcfg.fv_loss_stride, w // tcfg.fv_loss_stride
        batch["fv"] = torch.randint(0, 10, (b, s, fh, fw), generator=gen)
        T = torch.eye(4).repeat(b, s, 1, 1)
        T[:, :, 2, 3] = -2.0 * torch.arange(s, dtype=torch.float32)  # driving forward 2 m per offset
        batch["T_cami_cam0"] = T
        batch["weights"] = torch.tensor(tcfg.implicit_weights[:s]).expand(b, s).contiguous()
    return batch


def bench_stage(stage: str, profile: str, overrides: dict, steps: int, warmup: int) -> dict:
    cfg = load_profile(profile)
    tcfg = load_train_config(profile, None, overrides)
    image_wh = tuple(tcfg.train_image_wh or cfg.image_wh)
    torch.manual_seed(0)
    net = SkyEyeNet(cfg)
    for p in (net.bev_head if stage == "implicit" else net.fv_head).parameters():
        p.requires_grad_(False)
    if tcfg.channels_last:
        apply_channels_last(net)
    net.train()
    model = StageModel(net, stage, tcfg.fv_render)
    opt = make_optimizer([p for p in net.parameters() if p.requires_grad], tcfg, tcfg.base_lr(stage))
    precision = resolve_precision(tcfg.precision, torch.device("cpu"))
    if precision == "bf16_3d":
        autocast_refine(net, torch.device("cpu"))
    dtype = autocast_dtype(precision)
    gen = torch.Generator().manual_seed(0)
    b = tcfg.batch_size
    batches = [synthetic_batch(stage, cfg, tcfg, b, image_wh, gen) for _ in range(2)]
    if tcfg.channels_last:
        for bt in batches:
            bt["image"] = bt["image"].contiguous(memory_format=torch.channels_last)

    def one(i: int) -> float:
        with autocast(torch.device("cpu"), dtype):
            loss = stage_loss(model, batches[i % 2], tcfg, stage)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        return float(loss.detach())

    # forward FLOPs (FlopCounterMode over-counts the backward of grouped/depthwise convs, so the
    # step is reported as 3 x forward, the usual fwd + 2 x bwd estimate)
    with torch.no_grad(), FlopCounterMode(display=False) as fc:
        b0 = batches[0]
        if stage == "explicit":
            model(b0["image"], b0["K"])
        else:
            model(b0["image"], b0["K"], b0["T_cami_cam0"], tuple(b0["fv"].shape[-2:]))
    fwd = fc.get_total_flops() / b
    for i in range(warmup):
        one(i)
    walls, cpus = [], []
    for i in range(steps):
        t, c = time.perf_counter(), time.process_time()
        one(i)
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    wall = float(np.median(walls))
    cpu = float(np.median(cpus))
    return {"stage": stage, "batch_size": b, "image_wh": list(image_wh), "precision": precision,
            "threads": torch.get_num_threads(), "channels_last": tcfg.channels_last,
            "offsets_per_step": tcfg.implicit_offsets_per_step, "fv_loss_stride": tcfg.fv_loss_stride,
            "fv_render": tcfg.fv_render, "steps": steps, "wall_s_per_step_median": wall,
            "samples_per_s_wall": b / wall, "cpu_s_per_sample": cpu / b,
            "samples_per_s_2core_bound": 2.0 * b / cpu,
            "gflop_per_sample_fwd": fwd / 1e9, "gflop_per_sample_step_est": 3 * fwd / 1e9,
            "achieved_gflop_per_cpu_s": 3 * fwd * b / cpu / 1e9}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="lite")
    ap.add_argument("--steps", type=int, default=4)
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--stages", nargs="+", default=["explicit", "implicit"])
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="TrainConfig overrides (YAML values)")
    ap.add_argument("--variants", action="store_true", help="also the fp32 / full-offset / contiguous baselines")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    import yaml

    over = {k: yaml.safe_load(v) for k, v in (s.split("=", 1) for s in args.set)}
    torch.set_num_threads(int(over.pop("num_threads", 1)) or torch.get_num_threads())
    load_before = os.getloadavg()
    results = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
               "torch_threads": torch.get_num_threads(), "torch": torch.__version__,
               "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "loadavg_before": load_before,
               "conv_fp32": conv_throughput(None), "runs": []}
    if resolve_precision("auto", torch.device("cpu")) != "fp32":
        results["conv_bf16"] = conv_throughput(torch.bfloat16)
    variants = [dict(over)]
    if args.variants:  # the baseline (fp32, NCHW, 6 offsets, FV at half size, two-step warp) and ablations
        variants += [dict(over, precision="fp32", channels_last=False, implicit_offsets_per_step=0, fv_loss_stride=2,
                          fv_render="warp", batch_size=2),
                     dict(over, precision="fp32"), dict(over, precision="bf16"), dict(over, implicit_offsets_per_step=0)]
    for v in variants:
        for stage in args.stages:
            r = bench_stage(stage, args.profile, v, args.steps, args.warmup)
            r["overrides"] = v
            r["fraction_of_fp32_conv2d_per_core"] = r["achieved_gflop_per_cpu_s"] / results["conv_fp32"]["conv2d"]
            if "conv_bf16" in results:
                r["fraction_of_bf16_conv3d_per_core"] = r["achieved_gflop_per_cpu_s"] / results["conv_bf16"]["conv3d"]
            print(json.dumps(r), flush=True)
            results["runs"].append(r)
    results["loadavg_after"] = os.getloadavg()
    print("load average before", load_before, "after", results["loadavg_after"])
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()
