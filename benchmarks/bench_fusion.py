"""Temporal fusion on held-out synthetic drives: fused vs single-frame mIoU (near / far), cost per frame, memory.

1. Frames: the extract ``--extract`` (default the held-out ``/work/data/ex/test``: seeds 21 and 22, 200 frames each,
   lite-grid BEV GT, poses from the recorded odometry). Each scene is one drive; the maps restart between scenes.
2. Model: ``--model double`` (default) is :class:`skyeye_core.fusion.NoisyGtModel`, the BEV GT with a documented
   corruption (blocks of 4 x 4 cells relabelled with probability 10 % at the nearest row rising linearly to 50 %
   at the farthest; confidence 0.9 near to 0.5 far, by range only). ``--model PATH.onnx`` runs an exported
   SkyEye model on the extract's RGB frames instead (the node's preprocessing).
3. Quality: :class:`skyeye_core.fusion.FusionScorer`: the fused map against the GT accumulated into the same
   odom-frame window on the cells both observed (``map``), the fused map read back in each frame's grid against
   that frame's GT (``view``, split at half the grid depth into near and far), and the single-frame prediction
   on the same cells. IoU in percent, mIoU over the 8 BEV classes (and over the classes present).
4. Speed (one core: the process is pinned to one CPU with ``sched_setaffinity`` (``--cpu``, default 0),
   ``OMP/OPENBLAS/MKL_NUM_THREADS=1``, ``cv2.setNumThreads(1)``): CPU time of ``LocalMap.update`` per frame
   (resampling + evidence update), of ``LocalMap.view`` (the published arrays) and of both (``frame_cpu_ms``, the
   number the 5 ms target is about), p50 / p95 / mean, at the lite grid and the default 80 m map.
   ``--extract synthetic`` (used when the extract does not exist) drives a synthetic town on the lite grid (a road
   along a sine with sidewalks, buildings, terrain and parked cars; 90 degree field of view, 1 m per frame) through
   the same noisy-GT double; ``--speed-only`` skips the quality part.
5. Memory: ``LocalMap.nbytes`` at the start and the end of a drive, and the peak-RSS growth over the timed run
   and after its first 20 frames (the map's pages are touched by then).

Run under the heavy-job lock: ``flock /tmp/skyeye_heavy.lock timeout 900 .venv/bin/python benchmarks/bench_fusion.py``
-> benchmarks/results/fusion.json (summary in benchmarks/results/fusion.md). Speed only:
``flock /tmp/skyeye_heavy.lock timeout 600 .venv/bin/python benchmarks/bench_fusion.py --speed-only
--frames 200 --out benchmarks/results/fusion_speed.json``. (The pre-issue-19 reference copy and ``--reference``
were removed in the third wave: after the rewrite was reverted they were the same code.)
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import resource  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def load_avg() -> list[float]:
    return [round(v, 2) for v in os.getloadavg()]


def synthetic_frames(frames: int, seed: int = 0):
    """Yield ``(scene, index, pred, conf, gt, T_odom_grid, T_gt, ground_y_m)`` of a synthetic drive on the lite grid."""
    from skyeye_core.fusion import NoisyGtConfig, NoisyGtModel
    from skyeye_core.geometry import LITE_GRID, R_BASE_CAM_OPTICAL, bev_fov_mask, make_T, rpy_to_R

    h = 1.55
    K = np.array([[352.0, 0.0, 352.0], [0.0, 352.0, 96.0], [0.0, 0.0, 1.0]])
    fov = bev_fov_mask(LITE_GRID, K, (704, 192))
    xs, zs = LITE_GRID.bev_centres_m()
    X, Z = np.meshgrid(xs, zs)
    double = NoisyGtModel(LITE_GRID, NoisyGtConfig(seed=seed))
    for i in range(frames):
        x = float(i)
        T = make_T(rpy_to_R(0.0, 0.0, float(np.arctan(0.2 * np.cos(x / 40.0)))) @ R_BASE_CAM_OPTICAL,
                   [x, 8.0 * np.sin(x / 40.0), h])
        px = T[0, 0] * X + T[0, 2] * Z + T[0, 1] * h + T[0, 3]
        py = T[1, 0] * X + T[1, 2] * Z + T[1, 1] * h + T[1, 3]
        d = np.abs(py - 8.0 * np.sin(px / 40.0))
        gt = np.full(X.shape, 3, np.uint8)  # terrain
        gt[(np.floor(px / 15) + np.floor(py / 15)) % 3 == 0] = 2  # building blocks
        gt[d < 6.5] = 1  # sidewalk
        gt[d < 4.0] = 0  # road
        gt[(np.mod(px, 23.0) < 4.5) & (np.abs(d - 1.5) < 1.0)] = 6  # parked cars
        gt[~fov] = 255
        pred, conf = double(gt, i)
        yield 0, i, pred, conf, gt, T, T, h


def frames_of(ex, model, limit: int | None):
    """Yield ``(scene, index, pred, conf, gt, T_odom_grid, ground_y_m)`` in stamp order per scene."""
    from skyeye_core.geometry import levelled_T_odom_cam

    ground_y_m = float(ex.T_base_cam[2, 3])  # base_link is on the ground
    scenes: dict[int, list] = {}
    for f in ex.frames:
        if f.has.get("bev_gt"):
            scenes.setdefault(f.scene, []).append(f)
    onnx = None
    if model != "double":
        from skyeye_core.export.runtime import OnnxBevModel
        from skyeye_ros.node.preprocess import prepare_input

        onnx = OnnxBevModel(model, num_threads=1)
    for scene, frames in sorted(scenes.items()):
        frames = sorted(frames, key=lambda r: r.stamp_ns)[:limit]
        double = None
        if onnx is None:
            from skyeye_core.fusion import NoisyGtConfig, NoisyGtModel

            double = NoisyGtModel(ex.grid, NoisyGtConfig(seed=1000 + scene))
        for f in frames:
            gt = ex.bev_gt(f.index)
            T = levelled_T_odom_cam(f.T_odom_cam)
            if onnx is None:
                pred, conf = double(gt, f.index)
                T_pred = T
            else:
                rgb, K = prepare_input(ex.rgb(f.index), ex.K_of(f.index), onnx.metadata.image_wh)
                r = onnx.run(rgb, K)
                pred, conf = r.classes, r.confidence
                T_pred = np.asarray(f.T_odom_cam)  # the model's grid has the camera's axes (as the node places it)
            yield scene, f.index, pred, conf, gt, T_pred, T, ground_y_m


def pct(a) -> dict:
    a = np.asarray(a)
    return {"p50": round(float(np.percentile(a, 50)), 3), "p95": round(float(np.percentile(a, 95)), 3),
            "mean": round(float(a.mean()), 3)}


def time_map(lm, frames, rss_box: dict):
    """CPU ms of ``update`` and ``view`` per frame, and the cells each update touched."""
    upd, view, cells = [], [], []
    scene_prev = None
    for j, (scene, pred, conf, T_pred, h) in enumerate(frames):
        if j == 20:
            rss_box["warm"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        if scene != scene_prev:
            lm.reset()
            scene_prev = scene
        c0 = time.process_time()
        n = lm.update(pred, conf, T_pred, h)
        c1 = time.process_time()
        lm.view()
        c2 = time.process_time()
        upd.append((c1 - c0) * 1e3)
        view.append((c2 - c1) * 1e3)
        cells.append(n)
    return upd, view, cells


def breakdown(grid, cfg, frames) -> dict:
    """CPU ms per frame of the parts of ``LocalMap.update`` on a fresh map over the same frames: the resampling
    into map cells (``RollingWindow.sample_frame``), the evidence update (``LocalMap._fuse``) and the rest
    (input checks, LUTs, re-centring), each timed by wrapping the method on the instance."""
    from skyeye_core.fusion import LocalMap

    lm = LocalMap(grid, cfg)
    spent = {"sample_frame": 0.0, "fuse": 0.0}

    def timed(name, fn):
        def wrapper(*a, **kw):
            c0 = time.process_time()
            try:
                return fn(*a, **kw)
            finally:
                spent[name] += time.process_time() - c0
        return wrapper

    lm.window.sample_frame = timed("sample_frame", lm.window.sample_frame)
    lm._fuse = timed("fuse", lm._fuse)
    rows: dict = {"sample_frame": [], "fuse": [], "rest": []}
    scene_prev = None
    for scene, pred, conf, T_pred, h in frames:
        if scene != scene_prev:
            lm.reset()
            scene_prev = scene
        spent["sample_frame"] = spent["fuse"] = 0.0
        c0 = time.process_time()
        lm.update(pred, conf, T_pred, h)
        total = time.process_time() - c0
        rows["sample_frame"].append(spent["sample_frame"] * 1e3)
        rows["fuse"].append(spent["fuse"] * 1e3)
        rows["rest"].append((total - spent["sample_frame"] - spent["fuse"]) * 1e3)
    return {k: pct(v) for k, v in rows.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--extract", default="/work/data/ex/test", help="extract directory (held-out test split)")
    ap.add_argument("--model", default="double", help="'double' (noisy GT) or an exported .onnx")
    ap.add_argument("--fusion-config", default=None, help="FusionConfig YAML (default: the defaults)")
    ap.add_argument("--frames", type=int, default=None, help="at most this many frames per scene")
    ap.add_argument("--out", default=str(REPO / "benchmarks" / "results" / "fusion.json"))
    ap.add_argument("--cpu", type=int, default=0, help="pin the process to this CPU (one core)")
    ap.add_argument("--speed-only", action="store_true", help="skip the quality scores")
    args = ap.parse_args(argv)

    import cv2

    from skyeye_core.data.extract import Extract
    from skyeye_core.fusion import FusionScorer, LocalMap, NoisyGtConfig, load_fusion_config
    from skyeye_core.geometry import LITE_GRID

    cv2.setNumThreads(1)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {args.cpu})
    synthetic = args.extract == "synthetic" or not Path(args.extract).is_dir()
    if synthetic:
        print(f"{args.extract}: no extract there; using the synthetic lite-grid drive", file=sys.stderr)
        grid, source = LITE_GRID, synthetic_frames(args.frames or 200)
    else:
        ex = Extract(args.extract)
        grid, source = ex.grid, frames_of(ex, args.model, args.frames)
    cfg = load_fusion_config(args.fusion_config)
    t_start, load_start = time.perf_counter(), load_avg()
    # ---- quality ----
    scorer = None if args.speed_only else FusionScorer(grid, cfg)
    scene_prev = None
    frames = []
    for scene, _i, pred, conf, gt, T_pred, T_gt, h in source:
        if scorer is not None:
            if scene_prev is not None and scene != scene_prev:
                scorer.reset_maps()
            scorer.add(pred, conf, gt, T_pred, h, T_gt)
        scene_prev = scene
        frames.append((scene, pred, conf, T_pred, h))
    quality = scorer.result() if scorer is not None else None
    static = [n for n in ("road", "sidewalk", "building", "terrain")]
    dynamic = [n for n in ("person", "two_wheeler", "car", "truck")]

    def mean_of(res: dict, names: list[str]) -> float:
        return round(float(np.mean([res["per_class"][n] for n in names])), 3)

    if quality is not None:
        quality["by_group"] = {
            group: {half: {"single": mean_of(quality["single"][half], names),
                           "fused_view": mean_of(quality["view"][half], names)} for half in ("near", "far")}
            for group, names in (("static", static), ("dynamic", dynamic))
        }
    # ---- speed and memory (the same frames, fusion only) ----
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    lm = LocalMap(grid, cfg)
    nbytes0 = lm.nbytes
    rss_box: dict = {}
    upd, view, cells = time_map(lm, frames, rss_box)
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    rss_warm = rss_box.get("warm")
    parts = breakdown(grid, cfg, frames)
    doc = {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": "2-core CPU dev box", "python": platform.python_version(),
        "load_avg_start": load_start, "load_avg_end": load_avg(),
        "command": " ".join(["benchmarks/bench_fusion.py", *(argv if argv is not None else sys.argv[1:])]),
        "extract": "synthetic" if synthetic else str(args.extract), "scenes": sorted({s for s, *_ in frames}),
        "frames": len(frames), "cpu_affinity": sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "model": args.model,
        "double": NoisyGtConfig().__dict__ if args.model == "double" else None,
        "fusion_config": {k: getattr(cfg, k) for k in cfg.__dataclass_fields__},
        "map_cells": lm.window.n, "map_cell_m": lm.window.cell_m,
        "quality": quality,
        "speed_one_core": {"update_cpu_ms": pct(upd), "view_cpu_ms": pct(view),
                           "frame_cpu_ms": pct(np.add(upd, view)), "cells_per_frame": pct(cells), "frames": len(upd),
                           "update_parts_cpu_ms": parts},
        "memory": {"map_bytes_start": nbytes0, "map_bytes_end": lm.nbytes,
                   "rss_growth_kb_over_timed_run": int(rss1 - rss0),
                   "rss_growth_kb_after_frame_20": int(rss1 - rss_warm) if rss_warm is not None else None},
        "wall_s": round(time.perf_counter() - t_start, 1),
    }
    out = Path(args.out)
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(json.dumps(doc, indent=2) + "\n")
    os.replace(tmp, out)
    q = quality
    if q is not None:
        print(f"frames {len(frames)}; single mIoU {q['single']['miou']:.2f} (near {q['single']['near']['miou']:.2f}, "
              f"far {q['single']['far']['miou']:.2f}); fused map mIoU {q['miou']:.2f} on {q['observed_area_m2']:.0f} m2; "
              f"fused view {q['view']['miou']:.2f} (near {q['view']['near']['miou']:.2f}, "
              f"far {q['view']['far']['miou']:.2f})")
    print(f"update p50 {doc['speed_one_core']['update_cpu_ms']['p50']} ms, p95 {doc['speed_one_core']['update_cpu_ms']['p95']} "
          f"ms; view p50 {doc['speed_one_core']['view_cpu_ms']['p50']} ms; map {nbytes0 / 1e6:.1f} MB -> "
          f"{lm.nbytes / 1e6:.1f} MB; load {doc['load_avg_start']} -> {doc['load_avg_end']}; wrote {out}")
    sp = doc["speed_one_core"]["frame_cpu_ms"]
    print(f"frame (update + view) p50 {sp['p50']} ms, p95 {sp['p95']} ms on CPU {doc['cpu_affinity']}")
    print("update parts p50: " + ", ".join(f"{k} {v['p50']} ms" for k, v in parts.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
