"""``skyeye demo``: what ``make demo`` runs.

Today it opens the sample drive (``bags/sample_drive``; simulated into a temporary directory when
the checkout has no sample bag), prints its topics, frame count and the class histograms of the FV
labels and the BEV ground truth, and says where the contact sheet is. Later stages (replay through
a shipped ``lite`` model) extend this function.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from skyeye_core.classes import BEV_CLASSES, FV_CLASSES, IGNORE_ID

__all__ = ["demo", "class_histograms", "REPO_ROOT", "SAMPLE_BAG", "CONTACT_SHEET"]

REPO_ROOT = Path(__file__).resolve().parents[1]
SAMPLE_BAG = REPO_ROOT / "bags" / "sample_drive"
CONTACT_SHEET = REPO_ROOT / "bags" / "sample_drive_contact_sheet.png"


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


def demo(bag: str | Path | None = None, frames_if_simulated: int = 30) -> dict:
    """Show what is in the sample drive (or ``bag``); returns the summary dict that was printed."""
    from .bag import bag_info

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
        info = bag_info(bag)
        hist = class_histograms(bag)
    finally:
        if tmp is not None:
            tmp.cleanup()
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
