"""``skyeye train``: train the BEV network, stage 1 (implicit, FV labels through warped voxels) or
stage 2 (explicit, BEV pseudolabels or --labels gt), on extract directories. Runs as one process or
under ``torchrun --nproc_per_node N`` (DistributedDataParallel; gloo on CPU, NCCL on GPU)."""

from __future__ import annotations

import dataclasses
import json

NAME = "train"
HELP = ("train the BEV network on extract directories: --stage implicit (FV labels of later frames) "
        "or explicit (BEV pseudolabels; --labels gt for the supervised reference)")

# TrainConfig fields exposed as flags (the defaults come from the profile's train YAML / the dataclass)
_FLAGS = {
    "steps": (int, "optimiser steps (0 = epochs over the samples)"),
    "epochs": (float, "epochs at 100 %% of the labels (scaled for --percent)"),
    "batch_size": (int, "samples per step and process"),
    "lr": (float, "base learning rate of stage 1 (and stage 2 unless --lr-explicit)"),
    "lr_explicit": (float, "base learning rate of stage 2"),
    "seed": (int, "seed of init, sampler, augmentation and the --percent subset"),
    "num_threads": (int, "torch threads (0 = default)"),
    "num_workers": (int, "data-loader worker processes"),
    "precision": (str, "auto, fp32 or bf16"),
    "device": (str, "auto, cpu or cuda"),
    "checkpoint_every": (int, "steps between checkpoints"),
    "time_limit_min": (float, "stop cleanly after MIN minutes (checkpoint written; --resume continues)"),
    "stop_at_step": (int, "stop cleanly after this step of the schedule (--resume continues)"),
    "val_every": (int, "steps between validations on the --val extracts (0 = never)"),
    "val_frames": (int, "at most this many val frames (all --val extracts together, spread evenly)"),
    "val_labels": (str, "labels the val mIoU selects best.pt on: auto (those of --labels), pseudo or gt "
                        "(not allowed with --labels pseudo)"),
    "early_stop_patience": (int, "stop after this many validations without improvement (0 = off)"),
    "early_stop_min_delta": (float, "mIoU points an improvement must exceed"),
}


def add_arguments(p) -> None:
    from skyeye_core.train.config import TrainConfig

    defaults = {f.name: f.default for f in dataclasses.fields(TrainConfig)}
    p.add_argument("extracts", nargs="+", metavar="DIR", help="extract directories (skyeye extract)")
    p.add_argument("--stage", required=True, choices=("implicit", "explicit"), help="training stage")
    p.add_argument("--profile", default="lite", metavar="P", help="model profile: lite, paper or a YAML file (default lite)")
    p.add_argument("--out", required=True, metavar="RUN", help="run directory (config.yaml, last.pt, metrics.jsonl, ...)")
    p.add_argument("--init", metavar="CKPT", help="start from this checkpoint (a stage-1 RUN/last.pt, same profile)")
    p.add_argument("--labels", default="pseudo", choices=("pseudo", "gt"),
                   help="stage 2 labels: pseudolabels/ (default) or bev_gt/ (the supervised reference)")
    p.add_argument("--percent", type=float, default=100.0, metavar="P",
                   help="use a seeded P %% subset of each scene's labelled frames (0 < P <= 100; saved in RUN/subset.json)")
    p.add_argument("--val", nargs="+", metavar="DIR", default=None,
                   help="val extract directories: val mIoU every --val-every steps into RUN/metrics.jsonl, RUN/best.pt, "
                        "RUN/curve.png, early stopping (give it after the extract DIRs; default on --resume: the run's own)")
    p.add_argument("--config", metavar="YAML", help="train config replacing the packaged train_<profile>.yaml")
    p.add_argument("--resume", action="store_true", help="continue RUN/last.pt (same optimizer, schedule, sampler, RNG)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar / progress lines")
    p.add_argument("--json", metavar="FILE", help="write the run summary as JSON")
    g = p.add_argument_group("train config overrides (defaults: the profile's train YAML; dataclass defaults "
                             f"e.g. batch_size={defaults['batch_size']})")
    for name, (tp, help_text) in _FLAGS.items():
        g.add_argument("--" + name.replace("_", "-"), dest=name, type=tp, default=None, help=help_text)
    g.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                   help="any other TrainConfig field (YAML value), e.g. --set fv_loss_stride=2 flip=false")


def run(args) -> int:
    import yaml

    from skyeye_core.errors import InputError
    from skyeye_core.train import train

    overrides = {name: getattr(args, name) for name in _FLAGS if getattr(args, name) is not None}
    for item in args.set:
        if "=" not in item:
            raise InputError(f"--set {item!r}: expected KEY=VALUE")
        k, v = item.split("=", 1)
        overrides[k] = yaml.safe_load(v)
    summary = train(args.extracts, stage=args.stage, profile=args.profile, out=args.out, init=args.init,
                    labels=args.labels, percent=args.percent, config=args.config, resume=args.resume,
                    overrides=overrides, progress=not args.no_progress, val=args.val)
    line = json.dumps(summary)
    if args.json:
        from skyeye_core.atomic import atomic_write_text

        atomic_write_text(args.json, line + "\n")
    import os

    if int(os.environ.get("RANK", "0")) == 0:
        print(line)
    return 0
