"""BEV pseudolabels on held-out synthetic drives: IoU against the exact BEV GT, the Table 3 ablation, speed, memory.

Pipeline, every data step through the ``skyeye`` CLI:

1. ``skyeye simulate`` records one drive per held-out ``--seeds`` (default town, ``--size``, 10 Hz) into
   ``--cache-dir``; ``skyeye extract`` turns the bags into one extract (one scene per bag, paper grid GT).
   ``--extract DIR`` uses an existing extract instead (e.g. one with ``depth_pred/`` from ``skyeye predict-depth``).
2. Quality: ``skyeye pseudolabel EXTRACT --depth D --config ROW.yaml --out ...`` for every row below and every
   depth source in ``--depth`` (``gt``, ``pred``, ``geometric``, ``fused``, ``ipm`` = the IPM row; ``pred`` and
   ``fused`` are skipped, and said so, when ``depth_pred/`` is missing); IoU per class / mIoU / coverage from each
   ``report.json``. ``--rows full`` gives the one-row-per-source table (issue 10).
   Rows: full method; Table 3: no accumulation, IPM instead of depth, no clustering and no box, clustering without
   box; and ours vs the paper: the paper's label-only dynamic filter (no free-space check); with predicted depth
   also the noisy-depth recipe (max depth 20 m, flat classes on the fitted ground plane, 2 votes, 1 closing).
3. Speed (in-process, one core): per-window time at the paper grid (window t0-5..t0+30) cold (every frame lifted)
   and amortised (consecutive windows share lifted frames), and the same at the lite grid on the 2x-downsampled
   frames (the lite profile's 704x188 input); throughput of ``skyeye pseudolabel --workers 2``.
4. Memory: points and bytes of a window's accumulated cloud with the default voxel downsampling and without it,
   and the peak RSS of the timing process.

Run: ``.venv/bin/python benchmarks/bench_pseudolabels.py [--depth gt,pred,geometric,fused,ipm] [--extract DIR]``
(held-out shared data: ``--extract /work/data/ex/test --rows full --skip-speed``; tune on ``/work/data/ex/val`` only)
-> benchmarks/results/pseudolabels.json (summary in benchmarks/results/pseudolabels.md).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import resource
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
from _common import skyeye  # noqa: E402

RESULTS = REPO / "benchmarks" / "results" / "pseudolabels.json"
sys.path.insert(0, str(REPO))

ROWS = {
    "full": {},
    "no_accumulation": {"accumulate": False},
    "ipm_instead_of_depth": {"lift": "ipm"},
    "no_clustering_no_box": {"dynamic_mode": "points"},
    "clustering_no_box": {"dynamic_mode": "cluster"},
    "paper_dynamic_filter": {"free_space_check": False},
}
# a recipe for noisy predicted depth (docs/pseudolabels.md): scored with --depth pred only
PRED_ROWS = {
    "noisy_depth_recipe": {"max_depth_m": 20.0, "flat_depth": "ground_plane", "min_votes": 2, "closing_iterations": 1},
}
TABLE3_PAPER_MIOU = {"full": 30.49, "no_accumulation": 23.26, "ipm_instead_of_depth": 25.57,
                     "no_clustering_no_box": 29.79, "clustering_no_box": 28.40}


def make_extract(args, cache: Path) -> Path:
    bags = []
    for seed in [int(s) for s in args.seeds.split(",")]:
        bag = cache / f"drive_s{seed}_{args.frames}_{args.size}"
        if not bag.exists():
            skyeye("simulate", "--out", str(bag), "--frames", str(args.frames), "--size", args.size, "--seed", str(seed),
                   "--quiet")
        bags.append(str(bag))
    ex = cache / f"extract_{args.seeds.replace(',', '-')}_{args.frames}_{args.size}"
    if not (ex / "manifest.json").exists():
        skyeye("extract", *bags, "--out", str(ex), "--no-progress", "--overwrite")
    return ex


def quality(args, ex: Path, cache: Path) -> dict:
    out = {}
    for depth in args.depth.split(","):
        if depth == "ipm":  # the IPM row as a source of its own: lift ipm, no depth
            out["ipm"] = _run_row(args, ex, cache, "gt", "full", {"lift": "ipm"}, tag="ipm")
            continue
        if depth in ("pred", "fused") and not any((ex / "depth_pred").glob("*.npy")):
            out[depth] = {"skipped": f"{ex}/depth_pred/ is missing: run `skyeye predict-depth {ex}` first, then rerun "
                                     "with --extract and --depth pred"}
            print("skipping --depth pred:", out[depth]["skipped"], flush=True)
            continue
        out[depth] = {}
        rows = dict(ROWS, **PRED_ROWS) if depth == "pred" else ROWS
        for name, over in rows.items():
            if args.rows and name not in args.rows.split(","):
                continue
            out[depth][name] = _run_row(args, ex, cache, depth, name, over)
    return out


def _run_row(args, ex: Path, cache: Path, depth: str, name: str, over: dict, tag: str | None = None) -> dict:
    import yaml

    tag = tag or depth
    cfgp = cache / f"row_{tag}_{name}.yaml"
    cfgp.write_text(yaml.safe_dump(dict(over, vis_every=args.vis_every)))
    dst = cache / f"pl_{Path(ex).name}_{tag}_{name}"
    cmd = ["pseudolabel", str(ex), "--config", str(cfgp), "--out", str(dst), "--overwrite", "--quiet", "--workers",
           str(args.workers)]
    if over.get("lift") != "ipm":
        cmd[2:2] = ["--depth", depth]
    wall = skyeye(*cmd)
    rep = json.loads((dst / "report.json").read_text())
    print(f"  {tag} {name}: mIoU {rep['quality']['miou']:.1f} "
          + " ".join(f"{k} {v:.1f}" for k, v in rep["quality"]["iou"].items())
          + f" coverage {100 * rep['quality']['coverage']:.1f}", flush=True)
    return {"command": "skyeye " + " ".join(cmd), "config_overrides": over, "wall_s": round(wall, 1),
            "depth_source": rep.get("depth_source"), "iou": rep["quality"]["iou"], "miou": rep["quality"]["miou"],
            "miou_present": rep["quality"]["miou_present"], "coverage": rep["quality"]["coverage"],
            "frames": rep["frames"]["written"], "timing": rep["timing"], "memory": rep["memory"]}


def _time_windows(ex, grid, cfg, t0s, downsample: int):
    """Cold and amortised per-window seconds over consecutive targets ``t0s``."""
    import numpy as np

    from skyeye_core.geometry import scale_intrinsics
    from skyeye_core.pseudolabels.accumulate import T_cam0_cami, levelled_T_grid_cam
    from skyeye_core.pseudolabels.pipeline import FrameCloudCache, lift_frame, pseudolabel_window

    K = ex.K if downsample == 1 else scale_intrinsics(ex.K, 1 / downsample, 1 / downsample)
    frames: dict[int, tuple] = {}

    def arrays(i):
        if i not in frames:
            lab, d = ex.fv_semantic(i), ex.depth_gt(i)
            if downsample > 1:
                o = downsample // 2
                lab, d = lab[o::downsample, o::downsample], d[o::downsample, o::downsample]
            frames[i] = (np.ascontiguousarray(lab), np.ascontiguousarray(d))
        return frames[i]

    by_t0 = {w.t0: w.pseudolabel for w in ex.windows}  # the extract's windows.json
    windows = [list(by_t0[t0]) for t0 in t0s]
    for w in windows:  # read every PNG first: the timing is compute only
        for i in w:
            arrays(i)

    def window(t0, w, cache):
        clouds = [cache.get(i) for i in w]
        T0 = ex.frames[t0].T_odom_cam
        Ts = [T_cam0_cami(T0, ex.frames[i].T_odom_cam) for i in w]
        return pseudolabel_window(arrays(t0)[0], K, grid, cfg, clouds, Ts, depth0_m=arrays(t0)[1],
                                  T_grid_cam=levelled_T_grid_cam(T0))

    def loader(i):
        return lift_frame(*arrays(i), K, grid, cfg)

    cold = []
    for t0, w in list(zip(t0s, windows))[:3]:
        t = time.perf_counter()
        window(t0, w, FrameCloudCache(loader, capacity=64))
        cold.append(time.perf_counter() - t)
    cache = FrameCloudCache(loader, capacity=max(len(w) for w in windows) + 2)
    for i in windows[0]:
        cache.get(i)  # warm: the first window's frames
    t = time.perf_counter()
    stats = []
    for t0, w in zip(t0s[1:], windows[1:]):
        stats.append(window(t0, w, cache).stats)
    amort = (time.perf_counter() - t) / max(1, len(t0s) - 1)
    return {"cold_s_per_window": round(float(np.median(cold)), 3), "amortised_s_per_window": round(amort, 3),
            "window_frames": len(windows[1]), "steps_s_mean": {k: round(float(np.mean([s["seconds"][k] for s in stats])), 4)
                                                                 for k in stats[0]["seconds"]},
            "points_per_window": int(np.mean([s["points_accumulated"] for s in stats])),
            "cloud_mb_per_window": round(float(np.mean([s["cloud_bytes"] for s in stats])) / 2**20, 1),
            "frame_cache_mb": round(cache.nbytes / 2**20, 1),
            "image_wh": [int(arrays(t0s[0])[0].shape[1]), int(arrays(t0s[0])[0].shape[0])]}


def _time_geometric(ex, frames: list[int]) -> dict:
    """Milliseconds per frame of :func:`geometric_depth` at the extract's image size (one core, labels preloaded)."""
    import numpy as np

    from skyeye_core.depth.geometric import geometric_depth

    labs = [ex.fv_semantic(i) for i in frames]
    geometric_depth(labs[0], ex.K, ex.T_base_cam)  # tables cached per camera
    ts = []
    for lab in labs:
        t = time.perf_counter()
        geometric_depth(lab, ex.K, ex.T_base_cam)
        ts.append(time.perf_counter() - t)
    return {"median_ms": round(1e3 * float(np.median(ts)), 2), "max_ms": round(1e3 * float(np.max(ts)), 2),
            "frames": len(ts), "image_wh": list(ex.image_wh), "load_average": round(os.getloadavg()[0], 2)}


def speed_memory(args, ex_dir: Path) -> dict:
    from skyeye_core.data import Extract
    from skyeye_core.geometry import LITE_GRID, PAPER_GRID
    from skyeye_core.pseudolabels.config import PseudolabelConfig

    ex = Extract(ex_dir)
    lab = [f.index for f in ex.frames if f.labelled and f.scene == ex.frames[0].scene]
    t0s = lab[10: 10 + args.timing_windows]
    cfg = PseudolabelConfig()
    out = {"paper_grid": _time_windows(ex, PAPER_GRID, cfg, t0s, 1),
           "lite_grid_half_res": _time_windows(ex, LITE_GRID, cfg, t0s, 2)}
    nodown = PseudolabelConfig(voxel_m=0.001)  # effectively no downsampling: one point per lifted pixel
    out["paper_grid_no_voxel_downsampling"] = _time_windows(ex, PAPER_GRID, nodown, t0s[:4], 1)
    out["geometric_depth_ms_per_frame"] = _time_geometric(ex, lab[:40])
    out["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="11,12", help="held-out town seeds (the tests and tuning used 0, 2, 3)")
    ap.add_argument("--frames", type=int, default=100, help="frames per drive")
    ap.add_argument("--size", default="1408x376", help="image size (paper profile: 1408x376)")
    ap.add_argument("--extract", help="use this extract instead of simulating")
    ap.add_argument("--depth", default="pred,geometric,fused,gt,ipm",
                    help="depth sources to score (pred, geometric, fused, gt, ipm)")
    ap.add_argument("--rows", help=f"subset of {','.join(ROWS)}")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--vis-every", type=int, default=50)
    ap.add_argument("--timing-windows", type=int, default=12)
    ap.add_argument("--skip-speed", action="store_true")
    ap.add_argument("--skip-quality", action="store_true", help="only the speed/memory part")
    ap.add_argument("--geometric-timing-only", action="store_true",
                    help="speed part: only the ms per frame of the geometric depth source")
    ap.add_argument("--cache-dir", default=str(Path(tempfile.gettempdir()) / "skyeye_bench_pseudolabels"))
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args()
    cache = Path(args.cache_dir)
    cache.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    ex = Path(args.extract) if args.extract else make_extract(args, cache)
    res = {
        "benchmark": "pseudolabels",
        "date": datetime.date.today().isoformat(),
        "machine": f"2-core CPU dev box ({platform.machine()}), load average {os.getloadavg()[0]:.1f} at start",
        "extract": str(ex),
        "held_out_seeds": None if args.extract else args.seeds,
        "frames_per_drive": None if args.extract else args.frames,
        "image_size": args.size if not args.extract else None,
        "quality": {} if args.skip_quality else quality(args, ex, cache),
        "paper_table3_miou": TABLE3_PAPER_MIOU,
    }
    if args.geometric_timing_only:
        from skyeye_core.data import Extract

        e = Extract(ex)
        res["speed_memory"] = {"geometric_depth_ms_per_frame": _time_geometric(e, [f.index for f in e.frames][:60])}
    elif not args.skip_speed:
        res["speed_memory"] = speed_memory(args, ex)
    res["load_average_end"] = round(os.getloadavg()[0], 1)
    res["total_s"] = round(time.perf_counter() - t, 1)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(res, indent=1) + "\n")
    print(json.dumps(res.get("speed_memory", {}), indent=1))
    print("wrote", args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
