"""``predict_depth``: write ``depth_pred/NNNNNN.npy`` (float16 metres) for every frame of an extract.

The network runs at its profile size; the full-scale disparity is resized bilinearly to the
extract image size before it is inverted. ``depth_pred/_source.json`` names the checkpoint;
a rerun with the same checkpoint skips frames already written (resume), another checkpoint
needs ``overwrite``. With ``snap_edges_px`` > 0 the outline pixels of every vertical class of the frame's FV label
take their region's interior depth (:mod:`skyeye_core.depth.refine`; frames without a label keep the network's
depth); ``_source.json`` records the radius, and a rerun with another one also needs ``overwrite``.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from ..data.extract import Extract
from ..data.files import atomic_write_json, write_depth_npy
from ..errors import InputError
from ..progress import progress as progress_bar
from .checkpoint import load_depth_model
from .dataset import load_resized_rgb
from .refine import snap_edges

__all__ = ["predict_depth", "checkpoint_digest", "default_checkpoint", "resolve_checkpoint", "TRAIN_COMMAND",
           "SNAP_EDGES_PX"]

# Default outline radius of the edge snapping (px of the extract image): chosen on tuning towns 15 and 20, where every
# within-10 m class improved with it for the shipped 352x96 file and a 704x192 one; held-out towns 21 + 22 with the
# shipped file: abs rel 0.093 -> 0.089 (docs/extract_depth.md "Object edges").
SNAP_EDGES_PX = 4

TRAIN_COMMAND = ("skyeye train-depth EXTRACT_DIR --size 352x96 --threads 2 --out models/depth_lite.pt "
                 "(any extract directories with FV labels; see models/README.md)")


def default_checkpoint() -> Path:
    """The shipped depth model: ``models/depth_lite.pt`` of the repository."""
    return Path(__file__).resolve().parents[2] / "models" / "depth_lite.pt"


def resolve_checkpoint(checkpoint: str | Path | None, log: Callable[[str], object] = print) -> Path:
    """``checkpoint``, or the shipped model when None (said so); InputError naming the training command if absent."""
    if checkpoint is None:
        path = default_checkpoint()
        if not path.is_file():
            raise InputError(f"{path}: no shipped depth model; train one with `{TRAIN_COMMAND}` or pass --checkpoint")
        log(f"predict-depth: no --checkpoint given, using the shipped model {path}")
        return path
    path = Path(checkpoint)
    if not path.is_file():
        raise InputError(f"{path}: depth checkpoint not found; train one with `{TRAIN_COMMAND}`")
    return path


def checkpoint_digest(path: str | Path) -> str:
    """SHA-256 (first 16 hex digits) of a checkpoint file."""
    from ..model.torch_file import sha256_of

    return sha256_of(path)[:16]


def predict_depth(extract_dir: str | Path, checkpoint: str | Path | None = None, batch_size: int = 8,
                  overwrite: bool = False, num_threads: int | None = None, progress: bool = True,
                  log: Callable[[str], object] = print, snap_edges_px: int = SNAP_EDGES_PX) -> int:
    """Predict depth for every frame; returns the number of files written.

    ``checkpoint`` None = the shipped ``models/depth_lite.pt``. The network runs at its training size: an extract of
    another size with the same aspect ratio is rescaled (the prediction is resized back); another aspect ratio is
    an InputError (the metric scale would be wrong).
    """
    before = torch.get_num_threads()
    if num_threads:
        torch.set_num_threads(int(num_threads))
    try:
        return _predict(extract_dir, checkpoint, batch_size, overwrite, progress, log, int(snap_edges_px))
    finally:
        torch.set_num_threads(before)


def _predict(extract_dir, checkpoint, batch_size: int, overwrite: bool, progress: bool, log, snap_px: int) -> int:
    if snap_px < 0:
        raise InputError(f"snap_edges_px must be >= 0, got {snap_px}")
    ex = Extract(extract_dir)
    checkpoint = resolve_checkpoint(checkpoint, log)
    net, cfg, state = load_depth_model(checkpoint)
    (ew, eh), (nw, nh) = ex.image_wh, cfg.image_wh
    if abs((ew / eh) / (nw / nh) - 1.0) > 0.03:
        raise InputError(f"{checkpoint}: trained at {nw}x{nh} (aspect {nw / nh:.3f}) but {ex.root} is {ew}x{eh} "
                         f"(aspect {ew / eh:.3f}); extract with `skyeye extract --size` of that aspect or train a "
                         "checkpoint for this size")
    if (ew, eh) != (nw, nh):
        log(f"predict-depth: {ew}x{eh} frames rescaled to the network's {nw}x{nh} and back")
    if not state.get("complete"):
        log(f"{checkpoint}: warning: checkpoint of an unfinished training run (step {state['step']} of {state['total_steps']})")
    out_dir = ex.root / "depth_pred"
    out_dir.mkdir(exist_ok=True)
    meta_path = out_dir / "_source.json"
    meta = {"checkpoint": str(checkpoint), "digest": checkpoint_digest(checkpoint), "profile": cfg.name, "step": state["step"],
            "snap_edges_px": snap_px}
    if meta_path.is_file() and not overwrite:
        prev = json.loads(meta_path.read_text())
        if prev.get("digest") != meta["digest"]:
            raise InputError(f"{out_dir}: holds predictions of another checkpoint ({prev.get('checkpoint')}); pass --overwrite")
        if int(prev.get("snap_edges_px", 0)) != snap_px:
            raise InputError(f"{out_dir}: holds predictions with snap_edges_px {prev.get('snap_edges_px', 0)}, "
                             f"not {snap_px}; pass --overwrite")
    atomic_write_json(meta_path, meta)
    todo = [f.index for f in ex.frames if overwrite or not ex.path("depth_pred", f.index).is_file()]
    h, w = ex.image_wh[1], ex.image_wh[0]
    written, unlabelled = 0, 0
    with torch.no_grad(), progress_bar(total=len(todo), desc="predict-depth", unit="img", enabled=progress) as bar:
        for k in range(0, len(todo), batch_size):
            ids = todo[k: k + batch_size]
            x = torch.from_numpy(np.stack([load_resized_rgb(ex, i, cfg.image_wh).transpose(2, 0, 1) for i in ids])).float() / 255.0
            depth = net.predict_depth(x, out_hw=(h, w))[:, 0].numpy()
            for i, d in zip(ids, depth):
                if snap_px:
                    labels = ex.fv_semantic(i)
                    if labels is None or labels.shape != d.shape:
                        unlabelled += 1
                    else:
                        d = snap_edges(d, labels, snap_px)
                write_depth_npy(ex.path("depth_pred", i), d)
                written += 1
            bar.update(len(ids))
    if unlabelled:
        log(f"{out_dir}: {unlabelled} frames without an FV label of the image's size keep the network's depth at the edges")
    log(f"{out_dir}: {written} depth maps written ({len(ex) - len(todo)} already there)")
    return written
