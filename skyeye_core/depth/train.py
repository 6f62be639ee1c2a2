"""``train_depth``: self-supervised metric depth from extract directories (``skyeye train-depth``).

Adam with a step decay, the multi-scale photometric loss of :mod:`.losses` with the odometry
poses, checkpoints every ``train.checkpoint_every`` steps (atomic; rerunning with the same
``out`` resumes from the last one), and a loss curve written next to the checkpoint as
``<out stem>.curve.json``. An optional validation extract with ``depth_gt/`` adds abs rel and
delta<1.25 to the curve at every checkpoint.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..classes import FV_CLASSES
from ..config import replace_config
from ..data.files import atomic_write_json
from ..errors import InputError
from ..progress import progress as progress_bar
from .checkpoint import load_checkpoint, save_checkpoint
from .config import DepthConfig, depth_config_from_dict, depth_config_to_dict, load_depth_profile
from .dataset import DepthSamples, colour_jitter, flip_batch, load_resized_rgb, static_mask
from .losses import depth_loss
from .metrics import depth_metrics
from .network import build_depth_net
from .predict import checkpoint_digest

__all__ = ["TrainResult", "train_depth", "curve_path"]


@dataclass(frozen=True)
class TrainResult:
    checkpoint: Path
    steps: int
    final_loss: float
    elapsed_s: float
    curve: list
    already_complete: bool = False


def curve_path(out: str | Path) -> Path:
    """Where the loss curve of checkpoint ``out`` is written."""
    out = Path(out)
    return out.with_name(out.stem + ".curve.json")


def _val_frames(paths, limit: int = 24):
    from ..data.extract import Extract

    items = []
    for p in paths:
        ex = Extract(p)
        idx = [f.index for f in ex.frames if f.has.get("depth_gt")]
        if not idx:
            raise InputError(f"{p}: validation extract has no depth_gt/ frames")
        step = max(1, len(idx) // max(1, limit // len(paths)))
        items += [(ex, i) for i in idx[::step][: max(1, limit // len(paths))]]
    return items


def _validate(net, cfg: DepthConfig, val) -> dict:
    net.eval()
    rows = []
    with torch.no_grad():
        for ex, i in val:
            rgb = load_resized_rgb(ex, i, cfg.image_wh)
            x = torch.from_numpy(rgb.transpose(2, 0, 1).copy()).float()[None] / 255.0
            gt = ex.depth_gt(i)
            pred = net.predict_depth(x, out_hw=gt.shape)[0, 0].numpy()
            m = depth_metrics(pred, gt)
            if m:
                rows.append(m)
    net.train()
    if not rows:
        return {}
    return {k: float(np.mean([r[k] for r in rows])) for k in ("abs_rel", "a1")}


def train_depth(extracts: Sequence[str | Path], profile: str | Path | DepthConfig, out: str | Path, steps: int | None = None,
                val: list | None = None, overwrite: bool = False, num_threads: int | None = None,
                time_limit_s: float | None = None, progress: bool = True,
                log: Callable[[str], object] = print, image_wh: tuple[int, int] | None = None,
                init: str | Path | None = None) -> TrainResult:
    """Train the depth network on the frames of ``extracts`` and save it to ``out``.

    Args:
        extracts: extract directories (every frame with its source frames in the same scene).
        profile: ``lite`` / ``paper`` / a YAML path / a DepthConfig.
        out: checkpoint path; an unfinished checkpoint there with the same profile is resumed.
        steps: override ``train.steps``.
        image_wh: override the profile's training resolution ``image_wh`` (W, H), multiples of 32.
        val: extract directories with depth_gt/ to score at each checkpoint (curve only).
        overwrite: start from scratch even when ``out`` exists.
        num_threads: torch threads (default ``train.num_threads``; 0 = torch's default).
        time_limit_s: stop after this much training time in this call (checkpoint saved, not
            complete: the same command continues later).
        init: a depth checkpoint of the same network (encoder, decoder, depth range) whose weights start a new
            run (a fresh optimizer and schedule; e.g. the shipped ``models/depth_lite.pt`` on a new machine).
            Ignored when ``out`` is resumed.
    Raises:
        InputError: unreadable or incompatible ``init`` (names the file and the differing field).
    """
    cfg = profile if isinstance(profile, DepthConfig) else load_depth_profile(profile)
    if steps is not None:
        cfg = replace_config(cfg, {"train": {**depth_config_to_dict(cfg)["train"], "steps": int(steps)}})
    if image_wh is not None:
        try:
            cfg = replace_config(cfg, {"image_wh": [int(v) for v in image_wh]}, "--size")
        except (ValueError, TypeError) as exc:
            raise InputError(str(exc)) from None
    threads = cfg.train.num_threads if num_threads is None else num_threads
    before = torch.get_num_threads()
    if threads:
        torch.set_num_threads(int(threads))
    try:
        return _train(extracts, cfg, Path(out), val, overwrite, time_limit_s, progress, log, init)
    finally:
        torch.set_num_threads(before)


def _without_steps(config: dict) -> dict:
    """A checkpoint's config without ``train.steps`` (a longer schedule may extend a run)."""
    return {**config, "train": {k: v for k, v in config["train"].items() if k != "steps"}}


_NET_FIELDS = ("encoder", "decoder", "min_depth_m", "max_depth_m")  # what must match for --init weights to mean the same


def _init_weights(init: Path, cfg: DepthConfig) -> tuple[dict, dict]:
    """``(model state dict, {"path", "sha256_16"})`` of checkpoint ``init``, checked against the network of ``cfg``."""
    if not init.is_file():
        raise InputError(f"{init}: --init checkpoint not found")
    src = load_checkpoint(init)  # refuses anything but a depth checkpoint, naming the file
    have = depth_config_to_dict(depth_config_from_dict(src["config"], f"{init}:config"))
    want = depth_config_to_dict(cfg)
    for key in _NET_FIELDS:
        if have[key] != want[key]:
            raise InputError(f"{init}: config.{key} is {have[key]}, the run's network needs {want[key]}")
    return src["model"], {"path": str(init), "sha256_16": checkpoint_digest(init)}


def _train(extracts, cfg: DepthConfig, out: Path, val, overwrite: bool, time_limit_s, progress: bool, log,
           init: str | Path | None = None) -> TrainResult:
    tc = cfg.train
    extracts = [Path(e) for e in extracts]
    if not extracts:
        raise InputError("no extract directory given")
    state = None
    init_model, init_of = (_init_weights(Path(init), cfg) if init is not None and (overwrite or not out.exists())
                           else (None, None))
    if out.exists() and not overwrite:
        state = load_checkpoint(out)
        # a checkpoint written before a config field existed reads with that field's default
        state["config"] = depth_config_to_dict(depth_config_from_dict(state["config"], f"{out}:config"))
        if _without_steps(state["config"]) != _without_steps(depth_config_to_dict(cfg)):
            raise InputError(f"{out}: checkpoint of another profile/config; choose another --out or pass --overwrite")
        if state["config"]["train"]["steps"] != tc.steps and tc.steps and tc.steps > state["step"]:
            # a longer schedule (--steps N): continue from the checkpoint; the LR follows the new schedule
            log(f"{out}: extending the schedule from {state['config']['train']['steps']} to {tc.steps} steps")
            state["complete"] = False
        elif state["config"] != depth_config_to_dict(cfg):
            raise InputError(f"{out}: checkpoint trained for {state['step']} steps; --steps must be larger to extend it")
        if state.get("complete"):
            log(f"{out}: already trained ({state['step']} steps); nothing to do")
            return TrainResult(out, state["step"], state["curve"][-1]["loss"] if state["curve"] else math.nan,
                               state.get("elapsed_s", 0.0), state["curve"], already_complete=True)
    # the network first: a bad backbone_weights file fails now, not after minutes of loading frames
    torch.manual_seed(tc.seed)
    net = build_depth_net(cfg)
    with progress_bar(desc="load frames", unit="img", enabled=progress, leave=False) as bar:
        edge_classes = (tuple(FV_CLASSES.index(c) for c in cfg.loss.edge_hinge_classes)
                        if cfg.loss.edge_hinge_weight > 0 else None)
        propagate = ((cfg.loss.ground_propagate_offsets, cfg.loss.ground_propagate_min_sources,
                      cfg.loss.ground_propagate_agree_rel) if cfg.loss.ground_propagate_offsets else None)
        data = DepthSamples.from_extracts(extracts, cfg.image_wh, cfg.loss.source_offsets, progress=bar,
                                          labels=cfg.loss.semantic_mask,
                                          geometric=cfg.loss.ground_classes if cfg.loss.ground_weight > 0 else None,
                                          edge_classes=edge_classes, propagate=propagate,
                                          canopy_height_m=cfg.loss.ground_canopy_height_m,
                                          roof_height_m=cfg.loss.ground_roof_height_m,
                                          overhang_m=cfg.loss.ground_overhang_m,
                                          workers=max(1, torch.get_num_threads()))
    val_items = _val_frames([Path(v) for v in val]) if val else None
    total = tc.steps or max(1, tc.epochs * math.ceil(len(data) / tc.batch_size))
    opt = torch.optim.Adam(net.parameters(), lr=tc.lr, weight_decay=tc.weight_decay)
    gen = torch.Generator().manual_seed(tc.seed)
    step, curve, elapsed0 = 0, [], 0.0
    perm, pos = torch.randperm(len(data), generator=gen), 0
    if state is not None:
        net.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        step, curve, elapsed0 = state["step"], list(state["curve"]), state.get("elapsed_s", 0.0)
        gen.set_state(state["rng"]["gen"])
        torch.set_rng_state(state["rng"]["torch"])
        perm, pos = state["rng"]["perm"], state["rng"]["pos"]
        if len(perm) != len(data):
            raise InputError(f"{out}: checkpoint was trained on {len(perm)} samples, the extracts now give {len(data)}")
        log(f"{out}: resuming at step {step} of {total}" + (f" (--init {init} ignored)" if init is not None else ""))
    elif init_model is not None:
        net.load_state_dict(init_model)
        log(f"train-depth: weights from {init}")
    log(f"train-depth: {len(data)} samples from {len(extracts)} extract(s), {total} steps of {tc.batch_size}, "
        f"input {cfg.image_wh[0]}x{cfg.image_wh[1]}, {sum(p.numel() for p in net.parameters()) / 1e6:.2f} M params")
    if state is not None:
        init_of = state.get("init")
    net.train()
    decay_step = int(tc.lr_decay_at * total)
    t_start = time.perf_counter()
    stat_keys = ("photometric", "smoothness", "automask_frac", "ground", "edge_hinge", "moving_frac")
    acc: dict[str, list] = {"loss": [], **{k: [] for k in stat_keys}}

    def snapshot(complete: bool) -> None:
        elapsed = elapsed0 + time.perf_counter() - t_start
        save_checkpoint(out, {
            "config": depth_config_to_dict(cfg), "model": net.state_dict(), "optimizer": opt.state_dict(),
            "step": step, "total_steps": total, "complete": complete, "curve": curve, "elapsed_s": elapsed,
            "rng": {"gen": gen.get_state(), "torch": torch.get_rng_state(), "perm": perm, "pos": pos}, "extracts": [str(e) for e in extracts],
            "init": init_of,
        })
        atomic_write_json(curve_path(out), {"profile": cfg.name, "steps": total, "elapsed_s": elapsed, "curve": curve})

    with progress_bar(total=total, initial=step, desc="train-depth", unit="step", enabled=progress) as bar:
        while step < total:
            for g in opt.param_groups:
                g["lr"] = tc.lr * (tc.lr_decay if step >= decay_step else 1.0)
            if pos + tc.batch_size > len(perm):
                perm, pos = torch.randperm(len(data), generator=gen), 0
            ids = perm[pos: pos + tc.batch_size]
            pos += tc.batch_size
            batch = data.batch(ids)
            if cfg.augment.flip:
                batch = flip_batch(batch, torch.rand(len(ids), generator=gen) < 0.5)
            inp = batch["target"]
            if cfg.augment.colour_jitter > 0:
                jit = colour_jitter(inp, cfg.augment.colour_jitter, gen)
                keep = (torch.rand(len(ids), generator=gen) < 0.5)[:, None, None, None]
                inp = torch.where(keep, jit, inp)
            sig = net(inp)
            movable = ~static_mask(batch["labels"], cfg.loss.mask_dilate_px) if "labels" in batch else None
            loss, stats = depth_loss(sig, net.depth, batch["target"], batch["sources"], batch["K"], batch["T_src_tgt"],
                                     cfg.loss, geo_depth=batch.get("geo"), movable=movable, edge_bound=batch.get("edge"))
            if not torch.isfinite(loss):
                raise FloatingPointError(f"train-depth: loss is {float(loss)} at step {step}; lower train.lr")
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            step += 1
            acc["loss"].append(float(loss.detach()))
            for k in stat_keys:
                acc[k].append(stats[k])
            bar.update(1)
            if step % tc.log_every == 0 or step == total:
                point = {"step": step, **{k: float(np.mean(v)) for k, v in acc.items()}, "lr": opt.param_groups[0]["lr"],
                         "elapsed_s": round(elapsed0 + time.perf_counter() - t_start, 2)}
                acc = {k: [] for k in acc}
                if val_items and (step % tc.checkpoint_every == 0 or step == total):
                    point.update({f"val_{k}": v for k, v in _validate(net, cfg, val_items).items()})
                curve.append(point)
                bar.set_postfix(loss=f"{point['loss']:.4f}")
            if step % tc.checkpoint_every == 0 and step < total:
                snapshot(False)
            if time_limit_s is not None and time.perf_counter() - t_start >= time_limit_s and step < total:
                break
    done = step >= total
    if not done and (not curve or curve[-1]["step"] != step):
        curve.append({"step": step, **{k: float(np.mean(v)) for k, v in acc.items() if v},
                      "lr": opt.param_groups[0]["lr"], "elapsed_s": round(elapsed0 + time.perf_counter() - t_start, 2)})
    if val_items and curve and "val_abs_rel" not in curve[-1]:
        curve[-1].update({f"val_{k}": v for k, v in _validate(net, cfg, val_items).items()})
    snapshot(done)
    elapsed = elapsed0 + time.perf_counter() - t_start
    final = curve[-1].get("loss", math.nan) if curve else math.nan
    stop = "" if done else f" (time limit: stopped at step {step} of {total}; rerun to continue)"
    log(f"{out}: {step} steps in {elapsed:.0f} s, final loss {final:.4f}{stop}; curve in {curve_path(out)}")
    return TrainResult(out, step, final, elapsed, curve)
