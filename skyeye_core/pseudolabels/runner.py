"""``skyeye pseudolabel``: pseudolabels for every labelled frame of an extract directory, plus ``report.json``.

* Depth source (``cfg.depth``, ``--depth``): ``pred`` = ``depth_pred/``, ``gt`` = ``depth_gt/``, ``geometric`` =
  ground plane + stixels from the FV label and ``T_base_cam`` (:mod:`skyeye_core.depth.geometric`, computed here,
  nothing read), ``fused`` = ``depth_pred/`` checked against the geometry (:mod:`skyeye_core.depth.fused`).
  ``lift: ipm`` needs no depth (a ``--depth`` given with it is ignored, with a warning).
* Targets: every labelled frame that has depth of the chosen kind. Windows: the extract's ``windows.json``
  (``skyeye extract --pseudolabel-window B,A``: the one place the window is set), restricted to the frames that
  have depth. Frames without depth are skipped (no pseudolabel, no points for their neighbours), counted and
  named in the report with the command that makes the depth.
* Outputs in ``OUT`` (default ``DIR/pseudolabels``): ``NNNNNN.png`` (BEV ids in the picture view, 255 = no label,
  at the extract's GridSpec), ``vis/NNNNNN.png`` every ``vis_every``-th target, ``params.json`` and
  ``report.json`` (``report.shard-i-of-n.json`` for a shard). Each file is written atomically. A rerun with the
  same parameters resumes (complete PNGs are read back for the report, not recomputed); other parameters need
  ``overwrite``.
* ``workers`` processes take contiguous blocks of targets (neighbouring windows share lifted frames);
  ``shard=(i, n)`` processes block i of n of the targets, for several machines.
"""

from __future__ import annotations

import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from ..classes import BEV_CLASSES
from ..config import config_from_dict, config_to_dict, replace_config
from ..data.extract import Extract
from ..data.files import atomic_write_json, read_label_png, write_label_png
from ..data.merge import parse_shard, shard_range
from ..depth.fused import fuse_depth_checked
from ..depth.geometric import check_extrinsics, geometric_depth
from ..depth.ground_fit import estimate_extract_ground
from ..errors import InputError
from ..evaluate.confusion import ConfusionMeter, confusion_matrix
from ..geometry import T_cam0_cami, bev_fov_mask, inv_T, levelled_T_grid_cam, picture_to_tensor, tensor_to_picture
from ..progress import progress as progress_bar
from .config import DEPTH_SOURCES, PseudolabelConfig, load_pseudolabel_config
from .ipm import ipm_depth_map
from .pipeline import FrameCloudCache, lift_frame, pseudolabel_window
from .report import build_report, side_by_side, summarise_seconds, write_report, write_side_by_side

__all__ = ["pseudolabel", "run_pseudolabel", "plan_targets", "DEPTH_KINDS"]

DEPTH_KINDS = DEPTH_SOURCES
_HINT = {
    "pred": "run `skyeye predict-depth {dir}` to write depth_pred/ (or use --depth geometric, which needs none)",
    "fused": "run `skyeye predict-depth {dir}` to write depth_pred/ (or use --depth geometric, which needs none)",
    "gt": "depth_gt/ comes from the bag's depth topic at extraction (skyeye extract); use --depth geometric otherwise",
    "geometric": "geometric depth needs only the FV label",
}


@dataclass(frozen=True)
class _Job:
    extract_dir: str
    out_dir: str
    depth: str
    cfg: dict
    targets: tuple[tuple[int, tuple[int, ...]], ...]  # (t0, source frames)
    vis: tuple[int, ...]
    resume: bool
    T_base_cam: tuple | None = None  # fused: extrinsics corrected from the network's road (None = the extract's)


def _has_depth(ex: Extract, depth: str, i: int) -> bool:
    if depth == "gt":
        return ex.listed("depth_gt", i)  # listed but missing: InputError when read
    if depth == "geometric":
        return True
    return ex.path("depth_pred", i).is_file()


def plan_targets(ex: Extract, cfg: PseudolabelConfig, depth: str) -> tuple[list[tuple[int, tuple[int, ...]]], list[int], int]:
    """``(targets [(t0, sources)], frames missing depth, labelled count)``; InputError when nothing can be done."""
    labelled = np.array([f.labelled and bool(f.has.get("fv_semantic", True)) for f in ex.frames], dtype=bool)
    if not labelled.any():
        raise InputError(f"{ex.root}: no frame has an FV label (fv_semantic/); pseudolabels lift FV labels, so the bag "
                         "needs a semantic topic (see msg_configs/ topic maps) when it is extracted")
    windows = [w for w in ex.windows if 0 <= w.t0 < len(labelled) and labelled[w.t0]]
    if cfg.lift == "ipm":
        ok = labelled.copy()
    else:
        ok = np.array([bool(lab) and _has_depth(ex, depth, i) for i, lab in enumerate(labelled)], dtype=bool)
    missing = [int(i) for i in np.flatnonzero(labelled & ~ok)]
    if not ok.any():
        raise InputError(f"{ex.root}: no labelled frame has {depth} depth; " + _HINT[depth].format(dir=ex.root))
    targets = []
    for w in windows:
        if not ok[w.t0]:
            continue
        src = tuple(i for i in w.pseudolabel if 0 <= i < len(ok) and ok[i]) if cfg.accumulate else (w.t0,)
        targets.append((w.t0, src))
    return targets, missing, int(labelled.sum())


def _read_depth(ex: Extract, depth: str, i: int, shape: tuple[int, int]) -> np.ndarray:
    """Stored depth (H, W) of frame i: ``gt`` = depth_gt/, else depth_pred/."""
    d = ex.depth_gt(i) if depth == "gt" else ex.depth_pred(i)
    kind = "depth_gt" if depth == "gt" else "depth_pred"
    if d is None:
        raise InputError(f"{ex.path(kind, i)}: missing")
    if d.shape != shape:
        raise InputError(f"{ex.path(kind, i)}: depth {d.shape}, expected the FV label size {shape}")
    return d


def _finished_output(png: Path) -> np.ndarray | None:
    """(Z, X) tensor view of a pseudolabel PNG an earlier run completed; None when it is absent or unreadable
    (a damaged file is then recomputed and replaced atomically, never kept as a complete output)."""
    if not png.is_file():
        return None
    try:
        return picture_to_tensor(read_label_png(png))
    except InputError:
        return None


def _run_job(job: _Job, on_done=None) -> list[dict]:
    """Process a contiguous block of targets; one result dict per target (runs in a worker process).

    ``on_done(n)`` is called after each target (progress).
    """
    ex = Extract(job.extract_dir)
    cfg = config_from_dict(PseudolabelConfig, job.cfg)
    out = Path(job.out_dir)
    grid = ex.grid
    w, h = ex.image_wh
    fov = bev_fov_mask(grid, ex.K, (w, h)) if cfg.fov_mask else None
    ipm = ipm_depth_map(ex.K, (w, h), ex.T_base_cam, cfg.ipm_camera_height_m, cfg.max_depth_m) if cfg.lift == "ipm" else None
    T_bc = ex.T_base_cam if job.T_base_cam is None else np.asarray(job.T_base_cam, np.float64)
    # camera poses with the corrected extrinsics: T_odom_cam' = T_odom_base T_base_cam' = T_odom_cam T_base_cam^-1 T_base_cam'
    fix = None if job.T_base_cam is None else inv_T(ex.T_base_cam) @ T_bc

    def pose(i: int) -> np.ndarray:
        return ex.frames[i].T_odom_cam if fix is None else ex.frames[i].T_odom_cam @ fix

    labels: dict[int, np.ndarray] = {}
    rejected: dict[int, bool] = {}  # fused: frames whose geometry the check rejected (the network's depth used)

    def fv(i: int) -> np.ndarray:
        if i not in labels:
            lab = ex.fv_semantic(i)
            if lab is None:
                raise InputError(f"{ex.path('fv_semantic', i)}: missing although frames.jsonl marks frame {i} labelled")
            if lab.shape != (h, w):
                raise InputError(f"{ex.path('fv_semantic', i)}: label {lab.shape}, expected {(h, w)} (manifest image_wh)")
            if len(labels) > 64:
                labels.pop(next(iter(labels)))
            labels[i] = lab
        return labels[i]

    def depth_of(i: int) -> np.ndarray:
        if ipm is not None:
            return ipm
        if job.depth in ("pred", "gt"):
            return _read_depth(ex, job.depth, i, (h, w))
        geo = geometric_depth(fv(i), ex.K_of(i), T_bc, cfg.geometric)
        if job.depth == "geometric":
            return geo
        fused, rejected[i] = fuse_depth_checked(geo, _read_depth(ex, "pred", i, (h, w)), fv(i), cfg.fused)
        return fused

    def load(i: int):
        return lift_frame(fv(i), depth_of(i), ex.K_of(i), grid, cfg)

    cache = FrameCloudCache(load, capacity=max((len(s) for _, s in job.targets), default=1) + 2)
    vis = set(job.vis)
    results = []
    for t0, sources in job.targets:
        res = {"t0": t0, "resumed": False}
        png = out / f"{t0:06d}.png"
        t_start = time.perf_counter()
        lift_before = cache.lift_s
        bev = _finished_output(png) if job.resume else None
        if bev is not None:
            res["resumed"] = True
        else:
            clouds, Ts = [], []
            T0 = pose(t0)
            for i in sources:
                clouds.append(cache.get(i))
                Ts.append(T_cam0_cami(T0, pose(i)))
            depth0 = None
            if cfg.dynamic_consistency and (cfg.depth_consistency_rel is not None or cfg.free_space_check):
                depth0 = depth_of(t0)
            T_grid_cam = levelled_T_grid_cam(T0) if cfg.level_grid else None
            k0 = sources.index(t0)
            r = pseudolabel_window(fv(t0), ex.K_of(t0), grid, cfg, clouds, Ts, depth0_m=depth0, T_grid_cam=T_grid_cam,
                                   fov_mask_zx=fov, source_offsets=[k - k0 for k in range(len(sources))])
            bev = r.bev_zx
            write_label_png(png, tensor_to_picture(bev))
            res.update(window_s=r.stats["seconds"]["window"], steps_s=r.stats["seconds"],
                       points=r.stats["points_accumulated"], cloud_bytes=r.stats["cloud_bytes"], boxes=r.stats["boxes"],
                       lift_s=cache.lift_s - lift_before, cache_bytes=cache.nbytes)
            if job.depth == "fused":
                res["geometry_rejected"] = rejected.get(t0, False)
        gt = ex.bev_gt(t0)
        if gt is not None:
            if gt.shape != bev.shape:
                raise InputError(f"{ex.path('bev_gt', t0)}: {gt.shape}, expected the extract grid's {bev.shape}")
            cm, missed = confusion_matrix(gt, bev, len(BEV_CLASSES))
            res.update(cm=cm.tolist(), missed=missed.tolist())
        if t0 in vis:
            write_side_by_side(out / "vis" / f"{t0:06d}.png", side_by_side(fv(t0), bev, gt, ex.rgb(t0)))
        res["total_s"] = time.perf_counter() - t_start
        results.append(res)
        if on_done is not None:
            on_done(1)
    return results


def _chunks(items: list, k: int) -> list[list]:
    k = max(1, min(k, len(items)))
    return [items[len(items) * j // k: len(items) * (j + 1) // k] for j in range(k)]


def run_pseudolabel(
    extract_dir: str | Path,
    *,
    depth: str | None = None,
    config: PseudolabelConfig | str | Path | None = None,
    workers: int = 1,
    shard: tuple[int, int] | str | None = None,
    out_dir: str | Path | None = None,
    overwrite: bool = False,
    progress: bool = True,
) -> dict:
    """Write the pseudolabels and the report of one extract; returns the report dict.

    Args:
        extract_dir: the extract directory (``skyeye extract``).
        depth: ``pred`` | ``gt`` | ``geometric`` | ``fused``; None = the config's ``depth``.
        config: a :class:`PseudolabelConfig`, a YAML path, or None for the defaults.
        workers: processes (contiguous blocks of targets).
        shard: ``(i, n)`` or ``"i/n"``: only block i of n of the targets.
        out_dir: output directory (default ``extract_dir/pseudolabels``).
        overwrite: recompute everything even if ``out_dir`` holds outputs made with other parameters.
        progress: show a progress bar.
    """
    t_start = time.perf_counter()
    if depth is not None and depth not in DEPTH_KINDS:
        raise InputError(f"--depth {depth!r}: expected one of {DEPTH_KINDS}")
    cfg = config if isinstance(config, PseudolabelConfig) else load_pseudolabel_config(config)
    if depth is not None and cfg.lift == "ipm":
        print(f"warning: --depth {depth} is ignored: the config's lift: ipm uses no depth", file=sys.stderr)
    if depth is not None and depth != cfg.depth:
        cfg = replace_config(cfg, {"depth": depth})
    depth = cfg.depth
    si, sn = parse_shard(shard) if isinstance(shard, str) else (shard or (0, 1))
    if not 0 <= si < sn:
        raise InputError(f"shard {si}/{sn}: expected 0 <= i < n")
    if int(workers) < 1:
        raise InputError(f"--workers {workers}: expected >= 1")
    ex = Extract(extract_dir)
    if cfg.lift != "ipm" and depth in ("geometric", "fused"):
        check_extrinsics(ex.T_base_cam, f"{ex.root / 'manifest.json'}: T_base_cam")
    targets_all, missing, n_labelled = plan_targets(ex, cfg, depth)
    targets = [targets_all[j] for j in shard_range(len(targets_all), si, sn)]
    vis = tuple(t for k, (t, _) in enumerate(targets_all) if cfg.vis_every and k % cfg.vis_every == 0)
    out = Path(out_dir) if out_dir is not None else ex.root / "pseudolabels"
    recal = _recalibration(ex, cfg, targets_all) if depth == "fused" and cfg.lift != "ipm" and targets_all else None
    T_fix = tuple(map(tuple, recal["T_base_cam_corrected"])) if recal and recal["applied"] else None
    params = {"depth": "ipm" if cfg.lift == "ipm" else depth, "windows": {
        "source": "windows.json", "pseudolabel_before": ex.window_config.pseudolabel_before,
        "pseudolabel_after": ex.window_config.pseudolabel_after}, "config": config_to_dict(cfg), "grid": ex.grid.to_dict(),
              "extract_fingerprint": ex.manifest.get("fingerprint")}
    if T_fix is not None:
        params["T_base_cam_corrected"] = [list(r) for r in T_fix]  # resume only with the same correction
    ppath = out / "params.json"
    resume = False
    if ppath.is_file():
        try:
            prev = json.loads(ppath.read_text())
        except (OSError, json.JSONDecodeError):
            prev = None
        now = json.loads(json.dumps(params))
        resume = prev == now and not overwrite
        if not resume and not overwrite:
            keys = sorted(k for k in set(now) | set(prev or {}) if (prev or {}).get(k) != now.get(k))
            raise InputError(f"{out}: holds pseudolabels made with other parameters (params.json differs in "
                             f"{', '.join(keys) or 'its format'}); pass --overwrite to replace them or choose another "
                             "output directory")
    (out / "vis").mkdir(parents=True, exist_ok=True)
    atomic_write_json(ppath, params)
    jobs = [_Job(str(ex.root), str(out), depth, config_to_dict(cfg), tuple(c), vis, resume, T_fix)
            for c in _chunks(targets, int(workers)) if c]
    results: list[dict] = []
    bar = progress_bar(total=len(targets), desc="pseudolabel", unit="frame", enabled=progress)
    if len(jobs) <= 1:
        for job in jobs:
            results += _run_job(job, bar.update)
    else:
        with ProcessPoolExecutor(max_workers=len(jobs), mp_context=get_context("spawn")) as pool:
            for res in pool.map(_run_job, jobs):
                results += res
                bar.update(len(res))
    bar.close()
    report = _report(results, missing, n_labelled, len(targets_all), (si, sn), params, ex, depth,
                     time.perf_counter() - t_start, int(workers))
    if recal is not None:
        report["extrinsics_check"] = recal
    name = "report.json" if sn == 1 else f"report.shard-{si}-of-{sn}.json"
    write_report(out / name, report)
    report["path"] = str(out / name)
    return report


def _recalibration(ex: Extract, cfg: PseudolabelConfig, targets: list) -> dict | None:
    """``fused``: the drive's road plane in the network's depth (every 2nd target frame) against the extrinsics'
    (:func:`skyeye_core.depth.ground_fit.estimate_ground`); ``applied`` when the tilt exceeds
    ``fused.recalibrate_deg``. None when the check is off; ``applied`` False with a ``reason`` when no frame has
    enough road to fit."""
    if cfg.fused.recalibrate_deg is None:
        return None
    est = estimate_extract_ground(ex, "pred", sorted({t for t, _ in targets}), every=2)
    if est is None:
        return {"applied": False, "threshold_deg": cfg.fused.recalibrate_deg,
                "reason": "no target frame has 200 road points (every 2nd pixel) with network depth in 3-40 m"}
    out = est.to_dict()
    out["applied"] = bool(max(abs(est.pitch_deg), abs(est.roll_deg)) > cfg.fused.recalibrate_deg)
    out["threshold_deg"] = cfg.fused.recalibrate_deg
    if out["applied"]:
        out["hint"] = (f"the road in the network's depth is tilted by pitch {est.pitch_deg:+.2f} / roll "
                       f"{est.roll_deg:+.2f} degrees (camera {est.height_m:.3f} m above it, T_base_cam says "
                       f"{est.recorded_height_m:.3f} m) from the ground plane of {ex.root / 'manifest.json'}: "
                       "T_base_cam; the geometry used the corrected extrinsics. Fix /tf_static or re-extract with "
                       f"--T-base-cam '{est.T_base_cam_arg()}'")
    return out


def _report(results, missing, n_labelled, n_targets_all, shard, params, ex, depth, wall_s, workers) -> dict:
    meter = ConfusionMeter(len(BEV_CLASSES))
    evaluated = 0
    for r in results:
        if "cm" in r:
            meter.cm += np.asarray(r["cm"], dtype=np.int64)
            meter.missed += np.asarray(r["missed"], dtype=np.int64)
            evaluated += 1
    fresh = [r for r in results if not r["resumed"]]
    steps = {}
    for r in fresh:
        for k, v in r["steps_s"].items():
            steps.setdefault(k, []).append(v)
    per_window = [r["window_s"] + r["lift_s"] for r in fresh]
    frames = {
        "labelled": n_labelled,
        "targets_total": n_targets_all,
        "targets_this_run": len(results),
        "written": len(fresh),
        "resumed": len(results) - len(fresh),
        "evaluated_against_gt": evaluated,
        "skipped_missing_depth": len(missing),
        "missing_depth_frames": missing[:50],
        "shard": list(shard),
    }
    checked = [r["geometry_rejected"] for r in fresh if "geometry_rejected" in r]
    if checked:
        frames["geometry_rejected"] = int(sum(checked))
        if any(checked):
            frames["geometry_rejected_hint"] = (
                f"{sum(checked)} of {len(checked)} frame(s): the road's network depth disagrees with the ground plane "
                "of the extrinsics (fused.geometry_check_log), so they used the network's depth; check T_base_cam "
                "(/tf_static or --T-base-cam): --depth geometric would be wrong there")
    if missing:
        frames["missing_depth_hint"] = (f"{len(missing)} labelled frame(s) have no {depth} depth and were skipped; "
                                        + _HINT[depth].format(dir=ex.root))
    timing = {
        "wall_s": round(wall_s, 3),
        "workers": workers,
        "window_s": summarise_seconds([r["window_s"] for r in fresh]),
        "window_plus_lift_s": summarise_seconds(per_window),
        "steps_s_mean": {k: round(float(np.mean(v)), 5) for k, v in steps.items()},
        "note": "window_s: steps 2-7 of one window; window_plus_lift_s adds lifting the frames first used by it "
                "(lifted frames are cached across consecutive windows)",
    }
    memory = {
        "points_per_window_max": max((r["points"] for r in fresh), default=0),
        "cloud_bytes_max": max((r["cloud_bytes"] for r in fresh), default=0),
        "frame_cache_bytes_max": max((r["cache_bytes"] for r in fresh), default=0),
    }
    report = build_report(meter=meter, evaluated=evaluated, frames=frames, timing=timing, memory=memory, params=params)
    report["depth_source"] = params["depth"]
    return report


def pseudolabel(extract_dir: str | Path, depth: str | None = None, config: PseudolabelConfig | str | Path | None = None,
                workers: int = 1, shard: tuple[int, int] | str | None = None, **kwargs: Any) -> dict:
    """Pseudolabels for every labelled frame of an extract; returns the report (see :func:`run_pseudolabel`)."""
    return run_pseudolabel(extract_dir, depth=depth, config=config, workers=workers, shard=shard, **kwargs)

