"""Training samples of both stages from extract directories.

* ``implicit`` (stage 1): one sample per complete implicit window (``Extract.implicit_windows()``):
  the image of ``t0``, the FV labels of every window frame (offsets 0, 2, ..., 10 labelled
  frames) and the relative poses ``T_cami_cam0`` from the odometry.
* ``explicit`` (stage 2): one sample per labelled frame with a BEV label: ``pseudolabels/``
  (``labels="pseudo"``) or ``bev_gt/`` (``labels="gt"``), restricted to the ``--percent`` subset.

Items are addressed by ``(sample index, epoch)``: the flip, the colour jitter and the offsets
rendered this step come from a generator seeded by ``(seed, epoch, index)``, so a resumed or
distributed run draws exactly what the uninterrupted single-process run draws.
Images whose size differs from the training size are resized (area) with their intrinsics
scaled (:func:`skyeye_core.geometry.resize_intrinsics`); label maps are sampled at pixel centres.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from ..data.augment import check_flippable, colour_jitter, flip_sample
from ..data.extract import Extract
from ..errors import InputError
from ..geometry import GridSpec, relative_T_cami_cam0, resize_intrinsics
from .config import TrainConfig

__all__ = ["SampleRef", "TrainSamples", "sample_labels", "collate"]


@dataclass(frozen=True)
class SampleRef:
    """One training sample: extract number, target frame and (stage 1) the window frames."""

    extract: int
    t0: int
    scene: int
    frames: tuple[int, ...] = ()


def sample_labels(labels: np.ndarray, out_hw: tuple[int, int]) -> np.ndarray:
    """Nearest sampling of a label map ``(..., H, W)`` at the pixel centres of an ``out_hw`` grid."""
    h, w = labels.shape[-2:]
    if (h, w) == tuple(out_hw):
        return labels
    rows = np.minimum(((np.arange(out_hw[0]) + 0.5) * h / out_hw[0]).astype(np.int64), h - 1)
    cols = np.minimum(((np.arange(out_hw[1]) + 0.5) * w / out_hw[1]).astype(np.int64), w - 1)
    return labels[..., rows[:, None], cols[None, :]]


def _no_data(kind: str, paths: list[Path]) -> InputError:
    names = ", ".join(str(p) for p in paths)
    hint = {
        "implicit": "no complete implicit window (a labelled frame with labelled frames at offsets "
                    "0, 2, ..., 10 in the same scene); extract longer drives with `skyeye extract` "
                    "(windows.json) and FV labels",
        "pseudo": "no pseudolabels/; make them with `skyeye pseudolabel DIR` (after `skyeye predict-depth DIR`)",
        "gt": "no bev_gt/; it comes from `skyeye extract` of a bag with the BEV ground-truth topic "
              "(`skyeye simulate` bags have it)",
    }[kind]
    return InputError(f"{names}: {hint}")


class TrainSamples(torch.utils.data.Dataset):
    """The samples of one stage; ``dataset[(index, epoch)]`` is one augmented sample (tensors).

    Args:
        paths: extract directories.
        stage: ``implicit`` or ``explicit``.
        labels: ``pseudo`` or ``gt`` (explicit only).
        image_wh: training image size (W, H).
        grid: the model's grid (extract BEV grids must equal it).
        cfg: the train config (augmentation, loss stride, offsets per step, seed).
        subset: explicit only: ``{extract path: {scene: [frame, ...]}}`` frames allowed (None = all).
    """

    def __init__(self, paths, stage: str, labels: str, image_wh: tuple[int, int], grid: GridSpec,
                 cfg: TrainConfig, subset: dict | None = None) -> None:
        self.paths = [Path(p) for p in paths]
        if not self.paths:
            raise InputError("no extract directory given")
        self.extracts = [Extract(p) for p in self.paths]
        self.stage, self.labels, self.image_wh, self.grid, self.cfg = stage, labels, tuple(image_wh), grid, cfg
        if cfg.flip:
            check_flippable(grid)
        w, h = self.image_wh
        self.fv_hw = (h // cfg.fv_loss_stride, w // cfg.fv_loss_stride)
        self.samples: list[SampleRef] = []
        for e, ex in enumerate(self.extracts):
            if stage == "explicit" and ex.grid != grid:
                raise InputError(f"{ex.root}/manifest.json: BEV grid {ex.grid} differs from the profile's grid {grid}; "
                                 "extract with the profile's grid (skyeye extract --grid)")
            self.samples += self._collect(e, ex, subset)
        if not self.samples:
            raise _no_data("implicit" if stage == "implicit" else labels, self.paths)
        if stage == "implicit":
            n = {len(s.frames) for s in self.samples}
            if n != {len(cfg.implicit_weights)}:
                raise InputError(f"{self.paths[0]}/windows.json: implicit windows have {sorted(n)} frames but "
                                 f"implicit_weights has {len(cfg.implicit_weights)}")

    def _collect(self, e: int, ex: Extract, subset: dict | None) -> list[SampleRef]:
        scene_of = {f.index: f.scene for f in ex.frames}
        if self.stage == "implicit":
            return [SampleRef(e, w.t0, scene_of[w.t0], tuple(w.implicit)) for w in ex.implicit_windows()]
        kind = "pseudolabels" if self.labels == "pseudo" else "bev_gt"
        allowed = None
        if subset is not None:
            allowed = {int(i) for frames in subset.get(str(ex.root), {}).values() for i in frames}
        out = []
        for f in ex.frames:
            if not f.labelled and kind == "pseudolabels":
                continue
            if allowed is not None and f.index not in allowed:
                continue
            if ex.listed(kind, f.index):  # listed but missing: InputError when read
                out.append(SampleRef(e, f.index, f.scene))
        return out

    def labelled_by_scene(self) -> dict[str, dict[int, list[int]]]:
        """``{extract: {scene: [frame, ...]}}`` of every sample (what ``--percent`` draws from)."""
        out: dict[str, dict[int, list[int]]] = {}
        for s in self.samples:
            out.setdefault(str(self.extracts[s.extract].root), {}).setdefault(s.scene, []).append(s.t0)
        return out

    def __len__(self) -> int:
        return len(self.samples)

    def _rgb(self, ex: Extract, i: int) -> tuple[np.ndarray, np.ndarray]:
        rgb = ex.rgb(i)
        K = ex.K_of(i)
        src_wh = (rgb.shape[1], rgb.shape[0])
        if src_wh != self.image_wh:
            interp = cv2.INTER_AREA if self.image_wh[0] < src_wh[0] else cv2.INTER_LINEAR
            rgb = cv2.resize(rgb, self.image_wh, interpolation=interp)
            K = resize_intrinsics(K, src_wh, self.image_wh)
        return rgb, K

    def _fv(self, ex: Extract, i: int) -> np.ndarray:
        lab = ex.fv_semantic(i)
        if lab is None:
            raise InputError(f"{ex.path('fv_semantic', i)}: missing FV labels of a window frame")
        return sample_labels(lab, self.fv_hw)

    def load(self, idx: int) -> dict:
        """The un-augmented sample ``idx`` as numpy arrays."""
        s = self.samples[idx]
        ex = self.extracts[s.extract]
        rgb, K = self._rgb(ex, s.t0)
        out = {"image": rgb, "K": K}
        if self.stage == "implicit":
            out["fv"] = np.stack([self._fv(ex, i) for i in s.frames])
            T0 = ex.frames[s.t0].T_odom_cam
            out["T_cami_cam0"] = np.stack([relative_T_cami_cam0(T0, ex.frames[i].T_odom_cam) for i in s.frames])
            out["weights"] = np.asarray(self.cfg.implicit_weights, dtype=np.float32)
        else:
            lab = ex.pseudolabel(s.t0) if self.labels == "pseudo" else ex.bev_gt(s.t0)
            if lab is None or lab.shape != self.grid.bev_shape_zx:
                raise InputError(f"{ex.path('pseudolabels' if self.labels == 'pseudo' else 'bev_gt', s.t0)}: "
                                 f"expected a {self.grid.bev_shape_zx} BEV label map, got "
                                 f"{None if lab is None else lab.shape}")
            out["bev"] = lab
        return out

    def __getitem__(self, key: tuple[int, int]) -> dict:
        idx, epoch = key
        cfg = self.cfg
        rng = np.random.default_rng([cfg.seed, int(epoch), int(idx)])
        sample = self.load(idx)
        if self.stage == "implicit" and cfg.implicit_offsets_per_step and cfg.implicit_offsets_per_step < len(sample["fv"]):
            n = len(sample["fv"])
            k = cfg.implicit_offsets_per_step - 1
            pick = [0] + sorted((1 + rng.choice(n - 1, size=k, replace=False)).tolist()) if k > 0 else [0]
            wts = sample["weights"].copy()
            wts[1:] *= (n - 1) / max(k, 1)  # unbiased: E[sum of kept weights x loss] = full loss
            sample["fv"], sample["T_cami_cam0"], sample["weights"] = (
                sample["fv"][pick], sample["T_cami_cam0"][pick], wts[pick])
        flip = bool(cfg.flip and rng.random() < 0.5)
        if flip:
            sample = flip_sample(sample)
        sample["image"] = colour_jitter(sample["image"], rng, cfg.brightness, cfg.contrast, cfg.saturation)
        out = {
            "image": torch.from_numpy(np.ascontiguousarray(sample["image"].transpose(2, 0, 1))),
            "K": torch.from_numpy(np.asarray(sample["K"], np.float32)),
            "flip": torch.tensor(flip),
        }
        if "fv" in sample:
            out["fv"] = torch.from_numpy(sample["fv"].astype(np.int64))
            out["T_cami_cam0"] = torch.from_numpy(sample["T_cami_cam0"].astype(np.float32))
            out["weights"] = torch.from_numpy(sample["weights"].astype(np.float32))
        if "bev" in sample:
            out["bev"] = torch.from_numpy(sample["bev"].astype(np.int64))
        return out


def collate(items: list[dict]) -> dict:
    """Stack the items of one batch; ``image`` becomes float RGB in [0, 1]."""
    out = {k: torch.stack([it[k] for it in items]) for k in items[0]}
    out["image"] = out["image"].float().div_(255.0)
    return out

