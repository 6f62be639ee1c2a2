"""Training samples of the depth network from one or more extract directories.

A sample is a target frame and its source frames (``loss.source_offsets`` in extract indices,
same scene), all resized to the network size, with the intrinsics of that size and the
relative poses ``T_src_tgt = T_cami_cam0`` (cam0 = target) from the odometry. Images are
held in memory as uint8 (a 352x96 frame is 100 kB).
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch

from ..classes import FV_CLASSES, FV_VEGETATION
from ..data.extract import Extract
from ..errors import InputError
from ..geometry import relative_T_cami_cam0, resize_intrinsics

_CAR = FV_CLASSES.index("car")

__all__ = ["DepthSamples", "flip_batch", "colour_jitter", "load_resized_rgb", "static_mask", "DYNAMIC_FV"]


def load_resized_rgb(ex: Extract, i: int, wh: tuple[int, int]) -> np.ndarray:
    """RGB (H, W, 3) uint8 of frame ``i`` resized to ``wh`` (area interpolation when shrinking)."""
    rgb = ex.rgb(i)
    if (rgb.shape[1], rgb.shape[0]) == tuple(wh):
        return rgb
    interp = cv2.INTER_AREA if wh[0] < rgb.shape[1] else cv2.INTER_LINEAR
    return cv2.resize(rgb, tuple(wh), interpolation=interp)


@dataclass
class DepthSamples:
    """All samples of a set of extracts.

    Attributes:
        images: (N, 3, H, W) uint8 every used frame.
        targets: (M,) index into ``images`` of each sample's target.
        sources: (M, S) indices into ``images``.
        K: (M, 3, 3) float32 intrinsics at the network size.
        T_src_tgt: (M, S, 4, 4) float32.
        names: per sample ``"<extract>:<frame>"``.
        labels: (M, H, W) uint8 FV labels of the targets (nearest-resized; 255 = none), or None.
        geo: (M, 1, H, W) float16 geometric depth of the targets in metres (0 = none), or None.
        edge: (M, 1, H, W) float16 bounds of the targets in metres (the hinge of ``loss.edge_hinge_weight``): > 0 an
            upper bound (the bottom edge, :func:`skyeye_core.depth.geometric.bottom_edge_bound`, and tree crowns with
            ``canopy_height_m``), < 0 minus the lower end of a band (car roofs with ``roof_height_m``: at least their
            stixel depth, at most ``1 + loss.roof_band_rel`` times it), 0 = none; or None.
    """

    images: torch.Tensor
    targets: torch.Tensor
    sources: torch.Tensor
    K: torch.Tensor
    T_src_tgt: torch.Tensor
    names: list
    labels: torch.Tensor | None = None
    geo: torch.Tensor | None = None
    edge: torch.Tensor | None = None

    def __len__(self) -> int:
        return int(self.targets.shape[0])

    @classmethod
    def from_extracts(cls, paths: Iterable[str | Path], image_wh: tuple[int, int], offsets: tuple[int, ...],
                      progress: Any = None,
                      labels: bool = False, geometric: str | None = None,
                      edge_classes: tuple[int, ...] | None = None,
                      propagate: tuple[tuple[int, ...], int, float] | None = None,
                      canopy_height_m: float | None = None, roof_height_m: float | None = None,
                      overhang_m: tuple[tuple[str, float], ...] | None = None,
                      workers: int = 1) -> DepthSamples:
        """Collect every frame whose source frames exist in the same scene.

        Args:
            labels: also keep each target's FV label (the semantic mask of the photometric loss).
            geometric: ``"flat"`` / ``"geometric"``: also keep each target's geometric depth (flat classes only /
                flat + stixels), from its FV label and the extract's ``T_base_cam``; None = none.
            edge_classes: FV ids: also keep each target's bottom-edge bound (computed on the label resized to
                ``image_wh`` with the intrinsics of that size); None = none.
            propagate: ``(offsets, min_sources, agree_rel)``: with ``geometric="geometric"``, fill the target's
                pixels without geometric depth with the consistent depth carried from the earlier frames at
                ``offsets`` of the same scene (:mod:`.propagate`; frames before the scene's start are skipped).
            canopy_height_m: the geometric depth's vegetation height cap
                (:class:`~skyeye_core.depth.geometric.GeometricDepthConfig`); None = none. With ``edge_classes``
                the crown pixels it removes (and nothing carried refills) keep their stixel depth as an upper bound
                in ``edge`` (a crown is nearer than the vertical plane through its trunk's contact).
            roof_height_m: the car height cap of the target's own stixels (the same config): the car pixels it
                removes get no geometric depth and nothing carried either (the earlier frames' stixels put the
                roof on the face too); with ``edge_classes`` they keep their stixel depth as the lower end of a band
                in ``edge``, stored negated. The frames carried into a target keep their whole car runs, so a car
                without a contact in the target (cut by the bottom edge) keeps its carried depth as before.
            overhang_m: the stixels' overhang rule (``GeometricDepthConfig.overhang_m``), in the targets and the
                frames carried into them; None = off.
            workers: processes reading the extracts (one scene run of one extract per task, the longest first);
                the samples are the same, in the same order, for any number. With more than one, ``progress``
                advances by whole scenes.
        Raises:
            InputError: no frame of the extracts has all its source frames, or labels are needed and missing.
        """
        paths = [Path(p) for p in paths]
        opts = dict(image_wh=tuple(image_wh), offsets=tuple(offsets), labels=labels, geometric=geometric,
                    edge_classes=edge_classes, propagate=propagate, canopy_height_m=canopy_height_m,
                    roof_height_m=roof_height_m, overhang_m=overhang_m)
        if workers > 1:
            parts = _collect_parallel(paths, opts, workers, progress)
        else:
            parts = [_collect_extract(p, **opts, progress=progress) for p in paths]
        whole = _concat_parts(parts)
        if not len(whole["tgt"]):
            raise InputError(f"{', '.join(map(str, paths))}: no frame has its source frames {list(offsets)} in the same scene; "
                             "expected consecutive frames (is the extract too short or --every too large?)")
        return cls(
            images=torch.from_numpy(whole["imgs"]),
            targets=torch.from_numpy(whole["tgt"]),
            sources=torch.from_numpy(whole["srcs"]),
            K=torch.from_numpy(whole["Ks"]),
            T_src_tgt=torch.from_numpy(whole["Ts"]),
            names=whole["names"],
            labels=torch.from_numpy(whole["labs"]) if labels else None,
            geo=torch.from_numpy(whole["geos"])[:, None] if geometric is not None else None,
            edge=torch.from_numpy(whole["edges"])[:, None] if edge_classes is not None else None,
        )

    def batch(self, ids: torch.Tensor) -> dict[str, torch.Tensor]:
        """``target (B, 3, H, W)`` and ``sources (B, S, 3, H, W)`` float [0, 1], ``K``, ``T_src_tgt``; with labels
        ``labels (B, H, W)`` uint8, with geometric depth ``geo (B, 1, H, W)`` float32 metres, with the bounds
        ``edge (B, 1, H, W)`` float32 metres (> 0 upper bound, < 0 minus a band's lower end, 0 none)."""
        t = self.images[self.targets[ids]].float() / 255.0
        s = self.images[self.sources[ids]].float() / 255.0
        out = {"target": t, "sources": s, "K": self.K[ids].clone(), "T_src_tgt": self.T_src_tgt[ids].clone()}
        if self.labels is not None:
            out["labels"] = self.labels[ids]
        if self.geo is not None:
            out["geo"] = self.geo[ids].float()
        if self.edge is not None:
            out["edge"] = self.edge[ids].float()
        return out


DYNAMIC_FV: tuple[int, ...] = tuple(FV_CLASSES.index(n) for n in ("person", "two_wheeler", "car", "truck"))


def static_mask(labels: torch.Tensor, dilate_px: int = 1) -> torch.Tensor:
    """(B, 1, H, W) bool: True where the photometric loss may look (not a person / two-wheeler / car / truck
    pixel of ``labels`` (B, H, W) uint8, nor within ``dilate_px`` of one)."""
    lut = torch.zeros(256, dtype=torch.bool)
    lut[list(DYNAMIC_FV)] = True
    dyn = lut[labels.long()][:, None].float()
    if dilate_px > 0:
        k = 2 * dilate_px + 1
        dyn = torch.nn.functional.max_pool2d(dyn, k, stride=1, padding=dilate_px)
    return dyn < 0.5


def flip_batch(batch: dict[str, torch.Tensor], which: torch.Tensor) -> dict[str, torch.Tensor]:
    """Mirror the samples ``which`` (B,) bool left-right: images, ``cx -> W - 1 - cx`` and the
    poses conjugated by ``F = diag(-1, 1, 1, 1)`` (the mirrored world moves mirrored)."""
    if not bool(which.any()):
        return batch
    out = dict(batch)
    w = batch["target"].shape[-1]
    out["target"] = torch.where(which[:, None, None, None], batch["target"].flip(-1), batch["target"])
    out["sources"] = torch.where(which[:, None, None, None, None], batch["sources"].flip(-1), batch["sources"])
    K = batch["K"].clone()
    K[which, 0, 2] = (w - 1) - K[which, 0, 2]
    out["K"] = K
    F4 = torch.diag(torch.tensor([-1.0, 1.0, 1.0, 1.0]))
    T = batch["T_src_tgt"].clone()
    T[which] = F4 @ T[which] @ F4
    out["T_src_tgt"] = T
    if "labels" in batch:
        out["labels"] = torch.where(which[:, None, None], batch["labels"].flip(-1), batch["labels"])
    for key in ("geo", "edge"):
        if key in batch:
            out[key] = torch.where(which[:, None, None, None], batch[key].flip(-1), batch[key])
    return out


def colour_jitter(images: torch.Tensor, amount: float, gen: torch.Generator) -> torch.Tensor:
    """Brightness, contrast and saturation jitter (one draw per sample) of ``(B, 3, H, W)`` in [0, 1]."""
    b = images.shape[0]

    def draw():
        return 1.0 + (torch.rand(b, 1, 1, 1, generator=gen) * 2 - 1) * amount

    x = images * draw()
    mean = x.mean(dim=(1, 2, 3), keepdim=True)
    x = (x - mean) * draw() + mean
    grey = x.mean(dim=1, keepdim=True)
    x = (x - grey) * draw() + grey
    return x.clamp(0, 1)


def _collect_extract(path: Path, image_wh: tuple[int, int], offsets: tuple[int, ...], labels: bool,
                     geometric: str | None, edge_classes: tuple[int, ...] | None,
                     propagate: tuple[tuple[int, ...], int, float] | None, canopy_height_m: float | None = None,
                     roof_height_m: float | None = None, overhang_m: tuple[tuple[str, float], ...] | None = None,
                     progress: Any = None, span: tuple[int, int] | None = None) -> dict[str, Any]:
    """The samples of one extract as numpy arrays (``tgt`` / ``srcs`` index its own ``imgs``); see
    :meth:`DepthSamples.from_extracts` for the arguments. Keys: ``imgs (N, 3, H, W) uint8``, ``tgt (M,) int64``,
    ``srcs (M, S) int64``, ``Ks (M, 3, 3) float32``, ``Ts (M, S, 4, 4) float32``, ``names``, ``labs (M, H, W) uint8``,
    ``geos (M, H, W) float16``, ``edges (M, H, W) float16`` (the last three empty when not asked for).
    ``span = (a, b)``: only the targets among frames ``a .. b-1`` (their sources and earlier frames may lie outside)."""
    from .geometric import FLAT_FV, GeometricDepthConfig, bottom_edge_bound, geometric_depth
    from .propagate import carried_into

    geo_cfg = GeometricDepthConfig(canopy_height_m=canopy_height_m, overhang_m=overhang_m)  # targets + carried
    roof_cfg = GeometricDepthConfig(canopy_height_m=canopy_height_m, roof_height_m=roof_height_m,
                                    overhang_m=overhang_m)  # targets only
    W, H = image_wh
    imgs: list[np.ndarray] = []
    tgt, srcs, Ks, Ts, names, labs, geos, edges = [], [], [], [], [], [], [], []
    flat_lut = np.zeros(256, bool)
    flat_lut[list(FLAT_FV)] = True
    need_lab = labels or geometric is not None or edge_classes is not None
    reach = min(propagate[0]) if propagate else 0  # the earliest frame a target looks back to
    ex = Extract(path)
    slot: dict[int, int] = {}
    geo_of: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # frame -> (geometric depth, label), recent only

    def geo_label(i: int, lab_i: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        if i not in geo_of:
            lab_i = ex.fv_semantic(i) if lab_i is None else lab_i
            if lab_i is None:
                raise InputError(f"{ex.path('fv_semantic', i)}: missing; the ground-plane term needs the FV "
                                 "label of every training frame and of the earlier frames it carries")
            geo_of[i] = (geometric_depth(lab_i, ex.K_of(i), ex.T_base_cam, geo_cfg), lab_i)
        return geo_of[i]

    def get(i: int) -> int:
        if i not in slot:
            slot[i] = len(imgs)
            imgs.append(load_resized_rgb(ex, i, image_wh).transpose(2, 0, 1))
            if progress is not None:
                progress.update(1)
        return slot[i]

    fr = ex.frames
    for f in fr if span is None else fr[span[0]:span[1]]:
        idx = [f.index + o for o in offsets]
        if any(j < 0 or j >= len(fr) or fr[j].scene != f.scene for j in idx):
            continue
        if need_lab:
            lab = ex.fv_semantic(f.index)
            if lab is None:
                raise InputError(f"{ex.path('fv_semantic', f.index)}: missing; the semantic mask and the "
                                 "ground-plane term need the FV label of every training frame")
            small = cv2.resize(lab, tuple(image_wh), interpolation=cv2.INTER_NEAREST)
            if labels:
                labs.append(small)
            crown = None  # crown pixels above the canopy height: their run's contact depth, an upper bound
            roof = None  # car pixels above the roof height: their run's contact depth, the lower end of a band
            if geometric is not None:
                g = geo_label(f.index, lab)[0]
                roof_px = None
                if geometric == "geometric" and roof_height_m is not None:
                    # the cap applies to the target's own stixels; its roof pixels take no carried depth either (a
                    # car's earlier stixels put its roof on its face too), while a car without a contact in this
                    # frame (cut by the bottom edge) keeps the depth carried from earlier frames, roof included
                    capped = geometric_depth(lab, ex.K_of(f.index), ex.T_base_cam, roof_cfg)
                    roof_px = (g > 0) & (capped == 0)
                    roof = np.where(roof_px, g, np.float32(0.0))
                    g = capped
                if geometric == "flat":
                    g = np.where(flat_lut[lab], g, 0.0)
                elif propagate is not None:
                    keep = g > 0 if roof_px is None else (g > 0) | roof_px
                    g = np.where(keep, g, carried_into(ex, f.index, geo_label, *propagate))
                if geometric == "geometric" and edge_classes is not None and canopy_height_m is not None:
                    full = geometric_depth(lab, ex.K_of(f.index), ex.T_base_cam)
                    crown = np.where((lab == FV_VEGETATION) & (g == 0), full, np.float32(0.0))
                if edge_classes is None:
                    roof = None
                for j in [j for j in geo_of if j < f.index + reach]:  # no later target needs them
                    del geo_of[j]
                geos.append(cv2.resize(g, tuple(image_wh), interpolation=cv2.INTER_NEAREST).astype(np.float16))
            if edge_classes is not None:
                K_small = resize_intrinsics(ex.K_of(f.index), ex.image_wh, image_wh)
                e = bottom_edge_bound(small, K_small, ex.T_base_cam, edge_classes)
                if crown is not None:
                    e = np.where(e > 0, e, cv2.resize(crown, tuple(image_wh), interpolation=cv2.INTER_NEAREST))
                if roof is not None:
                    e = np.where(e > 0, e, -cv2.resize(roof, tuple(image_wh), interpolation=cv2.INTER_NEAREST))
                edges.append(e.astype(np.float16))
        tgt.append(get(f.index))
        srcs.append([get(j) for j in idx])
        Ks.append(resize_intrinsics(ex.K_of(f.index), ex.image_wh, image_wh))
        Ts.append([relative_T_cami_cam0(f.T_odom_cam, fr[j].T_odom_cam) for j in idx])
        names.append(f"{ex.root}:{f.index}")
    S = len(offsets)

    def stack(xs: list, shape: tuple, dtype) -> np.ndarray:
        return np.stack(xs).astype(dtype, copy=False) if xs else np.zeros((0, *shape), dtype)

    return {"imgs": stack(imgs, (3, H, W), np.uint8), "tgt": np.asarray(tgt, np.int64),
            "srcs": np.asarray(srcs, np.int64).reshape(-1, S), "Ks": stack(Ks, (3, 3), np.float32),
            "Ts": stack(Ts, (S, 4, 4), np.float32), "names": names, "labs": stack(labs, (H, W), np.uint8),
            "geos": stack(geos, (H, W), np.float16), "edges": stack(edges, (H, W), np.float16)}


def _scene_spans(ex: Extract) -> list[tuple[int, int]]:
    """``(first, end)`` frame ranges of the extract's consecutive runs of one scene."""
    fr, spans, a = ex.frames, [], 0
    for k in range(1, len(fr) + 1):
        if k == len(fr) or fr[k].scene != fr[a].scene:
            spans.append((a, k))
            a = k
    return spans


def _collect_parallel(paths: list[Path], opts: dict, workers: int, progress: Any) -> list[dict[str, Any]]:
    """:func:`_collect_extract` of every scene run of every path in ``workers`` spawned processes, the longest
    first; one part per path, in the order of ``paths``. A target's sources and carried frames are of its own
    scene, so the parts equal the serial ones whenever each scene is one run of frames (as ``skyeye extract``
    writes them); otherwise a frame of another run may be held twice, the samples still the same."""
    tasks = [(k, span) for k, p in enumerate(paths) for span in _scene_spans(Extract(p))]
    chunks: dict[tuple[int, tuple[int, int]], dict[str, Any]] = {}
    with ProcessPoolExecutor(min(workers, len(tasks)), mp_context=mp.get_context("spawn")) as pool:
        futs = {pool.submit(_collect_extract, paths[k], **opts, span=span): (k, span)
                for k, span in sorted(tasks, key=lambda t: t[1][0] - t[1][1])}
        for fut in as_completed(futs):
            chunks[futs[fut]] = part = fut.result()
            if progress is not None:
                progress.update(len(part["imgs"]))
    return [_concat_parts([chunks[t] for t in tasks if t[0] == k]) for k in range(len(paths))]


def _concat_parts(parts: list[dict[str, Any]]) -> dict[str, Any]:
    """One part from consecutive parts (frame spans, or extracts): image indices shifted, arrays joined."""
    if len(parts) == 1:
        return parts[0]
    base = np.cumsum([0] + [len(q["imgs"]) for q in parts[:-1]])
    out = {k: np.concatenate([q[k] for q in parts]) for k in ("imgs", "Ks", "Ts", "labs", "geos", "edges")}
    out["tgt"] = np.concatenate([q["tgt"] + b for q, b in zip(parts, base)])
    out["srcs"] = np.concatenate([q["srcs"] + b for q, b in zip(parts, base)])
    out["names"] = [n for q in parts for n in q["names"]]
    return out
