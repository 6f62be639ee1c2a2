"""``skyeye demo``: what ``make demo`` runs, and ``make demo-train``'s pipeline.

:func:`demo` shows what is in the sample drive (``bags/sample_drive``; simulated into a temporary directory when
the checkout has no sample bag): topics, frame count, class histograms of the FV labels and the BEV GT; then
replays it through the shipped model ``models/skyeye_lite_int8.onnx`` (the int8 of ``skyeye_lite.onnx``) through
the live ``skyeye_bev_node`` (``--through-node``) into ``runs/demo/`` and prints the mIoU table and the path of
``index.html``. Without the shipped model it says so and how to make one.

:func:`demo_train` is the whole pipeline from the bag at a small size (extract, depth, pseudolabels, both training
stages, export, replay), each step a ``skyeye`` sub-command, with its time.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from skyeye_core.classes import BEV_CLASSES, FV_CLASSES, IGNORE_ID
from skyeye_core.errors import InputError

from .shipped import DEFAULT_MODEL, REPO_MODELS

__all__ = ["demo", "demo_train", "class_histograms", "show_bag", "REPO_ROOT", "SAMPLE_BAG", "CONTACT_SHEET", "SHIPPED_MODEL",
           "DEMO_OUT"]

REPO_ROOT = Path(__file__).resolve().parents[1]
SAMPLE_BAG = REPO_ROOT / "bags" / "sample_drive"
CONTACT_SHEET = REPO_ROOT / "bags" / "sample_drive_contact_sheet.png"
SHIPPED_MODEL = REPO_MODELS / DEFAULT_MODEL  # the int8 of skyeye_lite.onnx (models/README.md)
DEMO_OUT = REPO_ROOT / "runs" / "demo"


def class_histograms(bag: Path, topic_map=None) -> dict:
    """Per-class counts of the FV labels (pixels) and the BEV GT (known cells) of a bag.

    Returns ``{"fv": {name: count}, "bev": {name: count}, "fv_frames": n, "bev_frames": n}``;
    the key ``"unknown"`` counts 255 / -1 entries.
    """
    from .bag import BagReader, load_topic_map
    from .convert import image_to_numpy, occupancy_to_bev

    tm = topic_map if topic_map is not None else load_topic_map()
    fv = np.zeros(256, dtype=np.int64)
    bev = np.zeros(256, dtype=np.int64)
    n_fv = n_bev = 0
    with BagReader(bag) as reader:
        wanted = [t for t in (tm.fv_semantic, tm.bev_gt) if t and t in reader.topics]
        for topic, _msgtype, _log_ns, msg in reader.messages(wanted):
            if topic == tm.fv_semantic:
                fv += np.bincount(image_to_numpy(msg).ravel(), minlength=256)[:256]
                n_fv += 1
            else:
                grid, _info = occupancy_to_bev(msg)
                bev += np.bincount(grid.view(np.uint8).ravel(), minlength=256)[:256]
                n_bev += 1

    def named(counts: np.ndarray, names: tuple[str, ...]) -> dict:
        out = {name: int(counts[i]) for i, name in enumerate(names)}
        out["unknown"] = int(counts[IGNORE_ID])
        return out

    return {"fv": named(fv, FV_CLASSES), "bev": named(bev, BEV_CLASSES), "fv_frames": n_fv, "bev_frames": n_bev}


def _print_histogram(title: str, counts: dict) -> None:
    known = sum(v for k, v in counts.items() if k != "unknown")
    print(f"  {title} ({known} labelled, {counts['unknown']} unknown):")
    for name, v in counts.items():
        if name == "unknown":
            continue
        share = 100.0 * v / known if known else 0.0
        print(f"    {name:12s} {share:6.2f} %  {'#' * int(round(share / 2))}")


def show_bag(bag: Path) -> dict:
    """Print the bag's topics, roles, frame counts and class histograms; returns the summary dict."""
    from .bag import bag_info

    info = bag_info(bag)
    hist = class_histograms(bag)
    print(f"SkyEye demo: {bag}")
    print(f"  duration {info['duration_s']:.1f} s, image {info['image']['width']}x{info['image']['height']} "
          f"{info['image']['encoding']}")
    for name, t in sorted(info["topics"].items()):
        rate = "" if t["rate_hz"] is None else f"{t['rate_hz']:6.1f} Hz"
        print(f"  {name:34s} {t['type']:32s} {t['count']:5d} msgs {rate}")
    roles = info["roles"]
    # one camera stream is enough: raw or compressed
    optional = {"image"} if roles.get("image_compressed") else {"image_compressed"} if roles.get("image") else set()
    missing = [r for r, t in roles.items() if t is None and r not in optional]
    print(f"  roles present: {sum(t is not None for t in roles.values())}/{len(roles) - len(optional)}"
          + (f" (missing: {', '.join(missing)})" if missing else ""))
    print(f"  frames: {hist['fv_frames']} FV label images, {hist['bev_frames']} BEV ground-truth grids")
    _print_histogram("FV label classes", hist["fv"])
    _print_histogram("BEV ground-truth classes", hist["bev"])
    if CONTACT_SHEET.is_file() and bag == SAMPLE_BAG:
        print(f"  contact sheet (FV frames, labels, BEV GT): {CONTACT_SHEET}")
    return {"bag": str(bag), "info": info, "histograms": hist}


def _missing_model(model: Path) -> InputError:
    if model == SHIPPED_MODEL:
        return InputError(f"no trained model at {model}: the shipped lite model is not in this checkout yet; "
                          "run `make demo-train` (trains a small one from the sample drive) or pass --model MODEL.onnx")
    return InputError(f"model {model}: file not found; expected an exported SkyEye .onnx")


def demo(bag: str | Path | None = None, model: str | Path | None = None, out: str | Path | None = None,
         through_node: bool = True, every: int = 10, summary_only: bool = False, frames_if_simulated: int = 30,
         num_threads: int = 0) -> dict:
    """Show the sample drive (or ``bag``), then replay it through ``model`` into ``out`` (see the module docstring).

    Returns ``{"bag", "info", "histograms", "replay": ReplayResult | None}``.
    Raises:
        InputError: the model does not exist (after the bag summary was printed), or replay errors.
    """
    tmp = None
    if bag is None:
        bag = SAMPLE_BAG
        if not (bag / "metadata.yaml").is_file():
            from .sim_record import record_drive

            tmp = tempfile.TemporaryDirectory(prefix="skyeye_demo_")
            bag = Path(tmp.name) / "drive"
            print(f"skyeye demo: no sample bag in this checkout; simulating {frames_if_simulated} frames into {bag}")
            record_drive(bag, frames_if_simulated, (704, 192), seed=0, compressed=True, depth_format="16UC1")
    bag = Path(bag)
    try:
        summary = show_bag(bag)
        summary["replay"] = None
        if summary_only:
            return summary
        model = Path(model) if model is not None else SHIPPED_MODEL
        if not model.is_file():
            raise _missing_model(model)
        out = Path(out) if out is not None else DEMO_OUT
        out.parent.mkdir(parents=True, exist_ok=True)
        from .commands.replay import print_summary
        from .replay import replay

        mode = "through the live skyeye_bev_node" if through_node else "offline"
        print(f"\nReplaying {bag} through {model} ({mode}) into {out} ...")
        res = replay(bag, model, out, through_node=through_node, every=every, overwrite=True, num_threads=num_threads)
        print_summary(res)
        summary["replay"] = res
        return summary
    finally:
        if tmp is not None:
            tmp.cleanup()


# ---- make demo-train -------------------------------------------------------------------------------------------
DEMO_TRAIN_OUT = REPO_ROOT / "runs" / "demo-train"
DEPTH_MODEL = REPO_ROOT / "models" / "depth_lite.pt"
DEMO_TRAIN_STEPS = 30  # optimiser steps per stage (batch 2): minutes on 2 cores; a pipeline check, not a good model
DEMO_TRAIN_EVERY = 2  # every 2nd frame of the drive (100 of the sample drive's 200)


def _pipeline(bag: Path, work: Path, steps: int) -> list[tuple[str, list[str] | None, str]]:
    """``[(step, skyeye argv or None to skip, note)]`` of the small pipeline (``work`` starts empty)."""
    ex = str(work / "extract")
    depth = (["predict-depth", ex, "--checkpoint", str(DEPTH_MODEL)], "") if DEPTH_MODEL.is_file() \
        else (None, f"skipped: no {DEPTH_MODEL.relative_to(REPO_ROOT)} (pseudolabels use geometric depth)")
    train = ["--steps", str(steps), "--batch-size", "2", "--no-progress"]
    return [
        ("extract", ["extract", str(bag), "--out", ex, "--every", str(DEMO_TRAIN_EVERY), "--grid", "lite",
                     "--no-progress"], ""),
        ("depth", *depth),
        ("pseudolabels", ["pseudolabel", ex, "--depth", "geometric", "--quiet"], ""),
        ("stage 1 (implicit)", ["train", ex, "--stage", "implicit", "--out", str(work / "stage1"), *train], ""),
        ("stage 2 (explicit)", ["train", ex, "--stage", "explicit", "--init", str(work / "stage1" / "last.pt"),
                                "--out", str(work / "stage2"), *train], ""),
        ("export", ["export", str(work / "stage2" / "last.pt"), "--out", str(work / "model.onnx")], ""),
        ("replay", ["replay", str(bag), "--model", str(work / "model.onnx"), "--out", str(work / "replay")], ""),
    ]


def demo_train(bag: str | Path | None = None, out: str | Path | None = None, steps: int = DEMO_TRAIN_STEPS) -> int:
    """Run the whole pipeline from ``bag`` (default the sample drive) at a small size, printing each step's time.

    Every step is a ``skyeye`` sub-command in a child process (the same commands a user runs); a sub-command that
    this checkout does not have yet stops the pipeline with a clear line. ``out`` (default ``runs/demo-train``) is
    emptied first. Returns the exit status (0 = all ran).
    """
    import shutil
    import subprocess
    import sys
    import time

    from .cli import command_modules

    bag = Path(bag) if bag is not None else SAMPLE_BAG
    work = Path(out) if out is not None else DEMO_TRAIN_OUT
    if work.exists():  # the demo's own scratch directory: every run starts from nothing
        shutil.rmtree(work)
    work.mkdir(parents=True)
    have = {m.NAME for m in command_modules()}
    times: list[tuple[str, str]] = []
    status = 0
    for name, argv, note in _pipeline(bag, work, steps):
        if argv is None:
            times.append((name, note))
            print(f"== {name}: {note}", flush=True)
            continue
        if argv[0] not in have:
            times.append((name, f"not run: this checkout has no `skyeye {argv[0]}` yet"))
            print(f"== {name}: `skyeye {argv[0]}` is not in this checkout yet; stopping", flush=True)
            status = 2
            break
        print(f"== {name}: skyeye {' '.join(argv)}", flush=True)
        t0 = time.perf_counter()
        rc = subprocess.call([sys.executable, "-m", "skyeye_ros.cli", *argv], cwd=REPO_ROOT)
        dt = time.perf_counter() - t0
        times.append((name, f"{dt:7.1f} s" + ("" if rc == 0 else f"  FAILED (exit {rc})")))
        if rc != 0:
            status = rc
            break
    print("\nmake demo-train: time per step")
    for name, t in times:
        print(f"  {name:20s} {t}")
    if status == 0:
        print(f"report: {(work / 'replay' / 'index.html').resolve()}")
    return status
