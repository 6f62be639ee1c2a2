"""``train``: both SkyEye training stages on extract directories (``skyeye train``).

Run directory (DESIGN.md section 7): ``RUN/config.yaml`` (resolved profile + train config +
stage, labels, percent, extracts, init), ``RUN/subset.json`` (explicit stage), ``RUN/last.pt`` and
``RUN/step_NNNNNN.pt`` (the project checkpoint format, temp-then-rename), ``RUN/metrics.jsonl``,
``RUN/tb/`` (TensorBoard, when installed); with ``val`` extracts (DESIGN.md section 8) also a
``"split": "val"`` row every ``val_every`` steps, ``RUN/best.pt`` (the best val mIoU so far) and
``RUN/curve.png`` (:mod:`.validate`, :mod:`.tracker`, :mod:`.curve`), and early stopping.
``resume=True`` continues from ``RUN/last.pt`` with the same optimizer, LR schedule, sampler
position and RNG state, and reaches the weights the uninterrupted run reaches.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import torch
import yaml

from ..atomic import atomic_write_text
from ..config import ConfigError, config_to_dict
from ..errors import InputError
from ..model.checkpoint import read_checkpoint, recover_last, save_checkpoint
from ..model.config import load_profile, profile_from_dict, profile_to_dict
from ..model.skyeye import SkyEyeNet
from ..progress import progress as progress_bar
from .config import TrainConfig, load_train_config, train_config_to_dict, train_profile_of
from .dataset import TrainSamples, collate
from .logbook import Logbook
from .runtime import (
    apply_channels_last,
    autocast,
    autocast_dtype,
    autocast_refine,
    pick_threads,
    resolve_precision,
    setup_runtime,
    teardown,
)
from .schedule import StepSampler, lr_at, make_optimizer, total_steps
from .steps import StageModel, stage_loss
from .subset import check_percent, draw_subset, load_subset, save_subset
from .tracker import ValTracker, val_row
from .validate import ValSet, selection_labels

__all__ = ["train", "STAGES", "LABELS"]

STAGES = ("implicit", "explicit")
LABELS = ("pseudo", "gt")
# fields that may change between an interrupted run and its --resume
_RESUME_FREE = ("time_limit_min", "num_threads", "num_workers", "log_every", "stop_at_step", "device",
                "val_every", "val_frames", "early_stop_patience", "early_stop_min_delta")
_DEFAULTS = train_config_to_dict(TrainConfig())


def _check_args(stage: str, labels: str, percent: float) -> float:
    if stage not in STAGES:
        raise InputError(f"--stage {stage!r}: expected one of {list(STAGES)}")
    if labels not in LABELS:
        raise InputError(f"--labels {labels!r}: expected one of {list(LABELS)}")
    return check_percent(percent)


# Modules a profile may add to a checkpoint's network at --init ("growing" it): each starts as the identity (a residual
# whose BN scale is 0), so the grown network begins where the checkpoint was.
_GROWN = {"lift_stride_v": ("encoder.fine_lat.", "encoder.fine_smooth.", "depth_head.fine_lat.", "depth_head.fine_smooth."),
          "context": ("bev_head.down.", "bev_head.lateral.", "bev_head.merge.")}


def _growth(old, new) -> tuple[str, ...]:
    """Which :data:`_GROWN` additions the profile ``new`` makes to the checkpoint profile ``old`` (both ModelConfig):
    ``lift_stride_v`` (``encoder.lift_stride_v`` 8 -> 4) and ``context`` (``bev_head.context`` () -> widths, same
    decoder)."""
    kinds = []
    if old.encoder.lift_stride_v == 8 and new.encoder.lift_stride_v == 4:
        kinds.append("lift_stride_v")
    if not old.bev_head.context and new.bev_head.context and old.bev_head.decoder == new.bev_head.decoder:
        kinds.append("context")
    return tuple(kinds)


def _load_init(net: SkyEyeNet, init: Path) -> dict:
    """Copy a (stage-1) checkpoint's weights into ``net``; InputError for another profile.

    The training profile may grow the checkpoint's network by the modules of :data:`_GROWN` (rows at stride 4, BEV
    context levels): those start as the identity and are the only weights the checkpoint may lack.
    """
    cfg, state, extra = read_checkpoint(init)
    kinds = _growth(cfg, net.cfg)
    grown = tuple(prefix for k in kinds for prefix in _GROWN[k])
    # backbone_weights only says where the initial weights came from (a finalised checkpoint drops it)
    enc_old = replace(cfg.encoder, backbone_weights=None)
    if "lift_stride_v" in kinds:
        enc_old = replace(enc_old, lift_stride_v=net.cfg.encoder.lift_stride_v)
    same_encoder = enc_old == replace(net.cfg.encoder, backbone_weights=None)
    differs = [name for name, same in (("name", cfg.name == net.cfg.name), ("grid", cfg.grid == net.cfg.grid),
                                       ("encoder", same_encoder), ("lifting", cfg.lifting == net.cfg.lifting)) if not same]
    if differs:
        raise InputError(f"--init {init}: checkpoint of profile {cfg.name!r} differs from the training profile "
                         f"{net.cfg.name!r} in {', '.join(differs)}; initialise from a checkpoint of the same profile")
    result = net.load_state_dict(state, strict=False)
    missing = [k for k in result.missing_keys if not k.startswith(grown)]
    if missing or result.unexpected_keys:
        raise InputError(f"--init {init}: weights do not match the profile ({(missing or result.unexpected_keys)[0]})")
    if grown:
        print(f"--init {init}: the profile grows the network by {len(grown)} modules that start as the identity "
              f"({', '.join(sorted(p.rstrip('.') for p in grown))})", file=sys.stderr)
    return extra


def _profile_difference(a: dict, b: dict) -> str:
    """The first profile section (``encoder``, ``lifting``, ...) in which two profile dicts differ, '' when equal;
    ``backbone_weights`` only says where the initial weights came from and is not compared."""
    def norm(d: dict) -> dict:
        try:  # fill fields added since the checkpoint was written with their defaults
            d = profile_to_dict(profile_from_dict(d))
        except (ConfigError, TypeError, ValueError):
            pass
        d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in d.items()}
        if isinstance(d.get("encoder"), dict):
            d["encoder"].pop("backbone_weights", None)
        return d
    na, nb = norm(a), norm(b)
    for key in sorted(set(na) | set(nb)):
        if na.get(key) != nb.get(key):
            return key
    return ""


def _comparable(config: dict) -> dict:
    """The train config fields a resume must keep (a field the checkpoint predates counts as its default)."""
    return {k: v for k, v in dict(_DEFAULTS, **config.get("train", {})).items() if k not in _RESUME_FREE}


def train(extract_dirs, *, stage: str, profile: str, out, init=None, labels: str = "pseudo", percent: float = 100.0,
          config=None, resume: bool = False, overrides: dict | None = None, progress: bool = True,
          val=None) -> dict:
    """Train stage ``stage`` of the SkyEye network of ``profile`` on ``extract_dirs`` into run directory ``out``.

    Args:
        extract_dirs: extract directories (``skyeye extract``; explicit: with ``pseudolabels/`` or ``bev_gt/``).
        stage: ``implicit`` (stage 1, FV labels of later frames through the warped voxels) or
            ``explicit`` (stage 2, BEV labels).
        profile: model profile (``lite``, ``paper`` or a YAML file).
        out: run directory.
        init: checkpoint to start from (a stage-1 ``last.pt``; same profile).
        labels: ``pseudo`` (``pseudolabels/``) or ``gt`` (``bev_gt/``, the supervised reference).
        percent: fraction of each scene's labelled frames used in stage 2 (seeded, ``RUN/subset.json``).
        config: train config YAML replacing the packaged ``train_<profile>.yaml``.
        resume: continue ``RUN/last.pt``.
        overrides: TrainConfig field values (e.g. ``{"steps": 200, "batch_size": 4}``).
        progress: progress bar / plain progress lines on stderr.
        val: val extract directories (``--val``): a validation every ``val_every`` steps into
            ``metrics.jsonl``, ``RUN/best.pt``, ``RUN/curve.png``, early stopping (``early_stop_patience``), and
            at the end of the run one validation of ``last.pt`` before and one after precise BN / logit
            adjustment (rows with ``"finalised": false / true``). None on ``--resume``: the run's own ``--val``.
    Returns:
        ``{"run", "last", "steps", "samples", "wall_s", "samples_per_s", "final_loss", "total_steps", "step",
        "complete", "val", "early_stop", "final_val"}`` (``steps``/``samples`` done in this call;
        ``final_loss`` the mean loss of the last log interval; ``val``: ``{"best_step", "best_miou", "best",
        "labels"}`` or None; ``early_stop``: the event row or None; ``final_val``: ``{"before", "after"}`` mIoU
        of last.pt around the finalisation, or None).
    """
    percent = _check_args(stage, labels, percent)
    run = Path(out)
    model_cfg = load_profile(profile)
    cfg = load_train_config(train_profile_of(profile, model_cfg.name), config, overrides)
    rt = setup_runtime(cfg.device)
    try:
        return _train(list(extract_dirs), stage, model_cfg, cfg, run, init, labels, percent, resume, progress, rt,
                      val)
    finally:
        teardown(rt)


def _train(extracts, stage, model_cfg, cfg: TrainConfig, run: Path, init, labels, percent, resume, progress, rt,
           val) -> dict:
    last = run / "last.pt"
    state = None
    if resume:
        if recover_last(run) is None:  # also restores a last.pt that a kill cut short during its first write
            raise InputError(f"{last}: nothing to resume (no checkpoint in {run}); run without --resume")
        _, weights, state = read_checkpoint(last)
        if state.get("stage") != stage:
            raise InputError(f"{last}: a {state.get('stage')!r} run, not --stage {stage}")
        if state.get("early_stopped"):
            raise InputError(f"{last}: the run stopped early at step {state['step']} (no val improvement in "
                             f"{state['early_stopped'].get('patience')} validations) and was finalised; start a new "
                             f"run with --init {run / 'best.pt'} instead of --resume")
        if val is None:
            val = ((state.get("config") or {}).get("val") or {}).get("dirs")
    elif last.is_file():
        raise InputError(f"{run}: already holds a run (last.pt); pass --resume to continue it or choose another --out")
    if rt.device.type == "cpu":
        torch.set_num_threads(pick_threads(cfg.num_threads))
    image_wh = tuple(cfg.train_image_wh or model_cfg.image_wh)
    val_dirs = [str(Path(v)) for v in ([val] if isinstance(val, (str, Path)) else (val or []))]
    valset = None
    if val_dirs:
        valset = ValSet(val_dirs, selection_labels(stage, labels if stage == "explicit" else None, cfg.val_labels),
                        cfg.val_frames, model_cfg.grid, cfg.fv_loss_stride)
    elif cfg.val_every and rt.main:
        print(f"train: no --val extract: {run} gets no validation curve, best.pt or early stopping", file=sys.stderr)
    run_config = {
        "stage": stage, "labels": labels if stage == "explicit" else None, "percent": percent,
        "extracts": [str(Path(e)) for e in extracts], "init": str(init) if init else None,
        "profile": config_to_dict(model_cfg), "train": train_config_to_dict(cfg), "world_size": rt.world,
        "image_wh": list(image_wh), "torch_threads": torch.get_num_threads(),
        "val": valset.describe() if valset is not None else None,
    }
    if state is not None:
        old = state.get("config", {})
        diff = _profile_difference(old.get("profile") or {}, run_config["profile"])
        if diff:
            raise InputError(f"{last}: trained with another model profile ({diff}); --resume needs the profile it was "
                             "started with (or start a new run)")
        if _comparable(old) != _comparable(run_config) or old.get("percent") != percent or old.get("labels") != run_config["labels"]:
            raise InputError(f"{last}: trained with another config/percent/labels; --resume needs the same settings")
    # ---- data ----------------------------------------------------------------------
    subset = None
    if stage == "explicit":
        full = TrainSamples(extracts, stage, labels, image_wh, model_cfg.grid, cfg)
        if percent < 100.0:
            sub_path = run / "subset.json"
            subset = load_subset(sub_path, percent, cfg.seed) if (resume and sub_path.is_file()) else \
                draw_subset(full.labelled_by_scene(), percent, cfg.seed)
            data = TrainSamples(extracts, stage, labels, image_wh, model_cfg.grid, cfg, subset=subset)
        else:
            subset, data = full.labelled_by_scene(), full
        if rt.main:
            save_subset(run / "subset.json", subset, percent, cfg.seed)
    else:
        data = TrainSamples(extracts, stage, labels, image_wh, model_cfg.grid, cfg)
    total = total_steps(cfg, len(data), rt.world, percent if stage == "explicit" else 100.0)
    # ---- network ------------------------------------------------------------------
    torch.manual_seed(cfg.seed)
    net = SkyEyeNet(model_cfg)
    if state is not None:
        net.load_state_dict(weights)
    elif init:
        _load_init(net, Path(init))
    unused = net.bev_head if stage == "implicit" else net.fv_head
    for p in unused.parameters():
        p.requires_grad_(False)
    net.to(rt.device)
    if rt.distributed and rt.device.type == "cuda":
        net = torch.nn.SyncBatchNorm.convert_sync_batchnorm(net)
    if cfg.channels_last:
        apply_channels_last(net)
    precision = resolve_precision(cfg.precision, rt.device)
    if precision == "bf16_3d":
        autocast_refine(net, rt.device)
    dtype = autocast_dtype(precision)
    net.train()
    model = StageModel(net, stage, cfg.fv_render)
    if rt.distributed:
        model = torch.nn.parallel.DistributedDataParallel(
            model, device_ids=[rt.device.index] if rt.device.type == "cuda" else None)
    base_lr = cfg.base_lr(stage)
    opt = make_optimizer([p for p in net.parameters() if p.requires_grad], cfg, base_lr)
    step = 0
    if state is not None:
        opt.load_state_dict(state["optimizer"])
        step = int(state["step"])
        rng = state.get("rng") or {}
        if "torch" in rng:
            torch.set_rng_state(rng["torch"])
    if rt.main:
        run.mkdir(parents=True, exist_ok=True)
        atomic_write_text(run / "config.yaml", yaml.safe_dump(run_config, sort_keys=False))
    book = Logbook(run, enabled=rt.main, start_step=step)
    tracker = ValTracker(run, cfg.early_stop_patience, cfg.early_stop_min_delta, write=rt.main)
    if state is not None:
        tracker.restore(state.get("val_state"), book.rows() if rt.main else [])
    samples_at = lambda s: s * cfg.batch_size * rt.world  # noqa: E731

    def make_extra(step_now: int, loss_now: float, complete: bool) -> dict:
        epoch = (step_now * rt.world * cfg.batch_size) // len(data)
        return {
            "config": run_config, "stage": stage,
            "optimizer": opt.state_dict(),
            "scheduler": {"kind": "multistep", "base_lr": base_lr, "milestones": list(cfg.milestones),
                          "gammas": list(cfg.gammas), "total_steps": total, "last_step": step_now},
            "rng": {"torch": torch.get_rng_state()},
            "step": step_now, "epoch": int(epoch), "total_steps": total, "complete": complete,
            "loss": float(loss_now), "precision": precision, "val_state": tracker.state(),
        }

    def snapshot(step_now: int, loss_now: float, complete: bool, **more) -> None:
        if not rt.main:
            return
        extra = dict(make_extra(step_now, loss_now, complete), **more)
        path = run / f"step_{step_now:06d}.pt"
        save_checkpoint(path, net, extra)
        save_checkpoint(last, net, extra)
        if cfg.keep_checkpoints:
            old = sorted(run.glob("step_*.pt"))[:-cfg.keep_checkpoints]
            for p in old:
                p.unlink(missing_ok=True)

    stop_at = min(cfg.stop_at_step or total, total)
    sampler = StepSampler(len(data), cfg.batch_size, cfg.seed, step, stop_at, rt.world, rt.rank)
    loader = torch.utils.data.DataLoader(data, batch_sampler=sampler, collate_fn=collate, num_workers=cfg.num_workers,
                                         persistent_workers=False)
    limit_s = None if cfg.time_limit_min is None else 60.0 * cfg.time_limit_min
    t_start = time.perf_counter()
    t_log, n_log, losses = t_start, 0, []
    done_steps, final_loss, last_loss = 0, math.nan, math.nan
    early = None

    def validate_now(step_now: int, loss_now: float) -> bool:
        """One validation of the training network; True when early stopping says stop (all ranks agree)."""
        if rt.main:
            res = valset.run(net, rt.device)
            row = val_row(res, step_now, samples_at(step_now), time.perf_counter() - t_start)
            tracker.record(row, net, make_extra(step_now, loss_now, False), book)
            bar.set_postfix(loss=f"{final_loss:.4f}", val_miou=f"{res['miou']:.2f}")
        stop = tracker.stop
        if rt.distributed:
            flag = torch.tensor([int(stop)], device=rt.device if rt.device.type == "cuda" else "cpu")
            torch.distributed.broadcast(flag, 0)
            stop = bool(flag.item())
        return stop
    in_update = False
    bar = progress_bar(total=total, desc=f"train {stage}", unit="step", enabled=progress and rt.main, initial=step)
    try:
        for batch in loader:
            if step >= stop_at:
                break
            batch = {k: v.to(rt.device, non_blocking=True) for k, v in batch.items()}
            if cfg.channels_last:
                batch["image"] = batch["image"].contiguous(memory_format=torch.channels_last)
            lr = lr_at(step, total, base_lr, cfg.milestones, cfg.gammas)
            for g in opt.param_groups:
                g["lr"] = lr
            with autocast(rt.device, dtype):
                loss = stage_loss(model, batch, cfg, stage)
            if not torch.isfinite(loss):
                raise FloatingPointError(f"{run}: loss became {loss.item()} at step {step}; lower the learning rate")
            opt.zero_grad(set_to_none=True)
            loss.backward()
            in_update = True
            opt.step()
            in_update = False
            step += 1
            done_steps += 1
            last_loss = float(loss.detach())
            losses.append(last_loss)
            n_log += batch["image"].shape[0] * rt.world
            bar.update(1)
            if step % cfg.log_every == 0 or step == total:
                now = time.perf_counter()
                sps = n_log / max(now - t_log, 1e-9)
                final_loss = sum(losses) / len(losses)
                rec = {"step": step, "samples": samples_at(step), "epoch": (step * rt.world * cfg.batch_size) / len(data), "loss": final_loss,
                       "lr": lr, "samples_per_s": sps, "wall_s": now - t_start}
                book.log(rec)
                bar.set_postfix(loss=f"{final_loss:.4f}", samples_s=f"{sps:.2f}")
                t_log, n_log, losses = now, 0, []
            if valset is not None and cfg.val_every and step % cfg.val_every == 0 and step < total \
                    and validate_now(step, last_loss):
                early = {"event": "early_stop", "step": step, "samples": samples_at(step),
                         "best_step": tracker.best_step, "best_miou": tracker.best_miou,
                         "patience": cfg.early_stop_patience, "min_delta": cfg.early_stop_min_delta,
                         "labels": valset.labels, "wall_s": round(time.perf_counter() - t_start, 3)}
                book.log(early)
                break
            if step % cfg.checkpoint_every == 0 and step < total:
                snapshot(step, last_loss, False)
            if limit_s is not None and time.perf_counter() - t_start >= limit_s:
                break
    except KeyboardInterrupt:
        if not in_update and done_steps:
            snapshot(step, last_loss, False)
        raise
    finally:
        bar.close()
    final_val = None
    try:
        if losses:
            final_loss = sum(losses) / len(losses)
        if done_steps or state is None:
            snapshot(step, last_loss if done_steps else math.nan, step >= total,
                     **({"early_stopped": early} if early else {}))
            if rt.main and (step >= total or early):  # precise BN + logit adjustment (precise_bn.py)
                final_val = _finalise(last, extracts, stage, valset, tracker, book, step, samples_at(step),
                                      t_start, rt.device)
        elif rt.main and state.get("complete") and "bn_recalibrated" not in state:  # killed while finalising
            final_val = _finalise(last, extracts, stage, valset, tracker, book, step, samples_at(step), t_start,
                                  rt.device)
    finally:
        book.close()
    wall = time.perf_counter() - t_start
    samples = done_steps * cfg.batch_size * rt.world
    return {"run": str(run), "last": str(last), "steps": done_steps, "samples": samples, "wall_s": wall,
            "samples_per_s": samples / wall if wall > 0 else 0.0, "final_loss": final_loss,
            "total_steps": total, "step": step, "complete": step >= total,
            "val": dict(tracker.summary(), labels=valset.labels) if valset is not None else None,
            "early_stop": early, "final_val": final_val}


def _finalise(last: Path, extracts, stage: str, valset, tracker: ValTracker, book: Logbook, step: int, samples: int,
              t_start: float, device) -> dict | None:
    """Precise BN + logit adjustment of ``last.pt``; with a val set, one val row of last.pt before and one after
    (``"finalised": false / true``; the second may become ``best.pt``, neither moves the early-stop count)."""
    from ..model.checkpoint import load_checkpoint
    from .precise_bn import finalise_run

    def score(finalised: bool) -> float:
        net, extra = load_checkpoint(last)
        row = val_row(valset.run(net, device), step, samples, time.perf_counter() - t_start, finalised=finalised)
        tracker.record(row, net, extra, book, counts=False)
        return row["miou"]

    before = score(False) if valset is not None else None
    finalise_run(last, [str(d) for d in extracts], stage)
    if valset is None:
        return None
    return {"before": before, "after": score(True)}
