"""Extraction throughput of ``skyeye extract`` at 704x192 from an MCAP bag (target >= 50 frames/s on 2 cores).

The bag is a simulated drive (``skyeye_ros.sim_record.record_drive``: rgb8 image, FV labels,
odometry, depth GT, BEV GT on the paper grid, /tf_static), recorded once into --cache-dir.
Measured: wall time of the whole extract (both passes, PNG encoding, metadata), frames/s, with
and without the evaluation topics (depth/BEV GT: the BEV GT is a 704x768 grid per frame), for
1 and 2 worker threads; the index pass alone.

Run: ``.venv/bin/python benchmarks/bench_extract.py`` -> benchmarks/results/extract.json
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

RESULTS = REPO / "benchmarks" / "results" / "extract.json"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--size", default="704x192")
    ap.add_argument("--cache-dir", default=str(Path(tempfile.gettempdir()) / "skyeye_bench_extract"))
    ap.add_argument("--repeat", type=int, default=2, help="runs per configuration (best is reported)")
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.split("x"))

    from skyeye_ros.bag import load_topic_map
    from skyeye_ros.extract import extract
    from skyeye_ros.extract.index import scan_bag
    from skyeye_ros.sim_record import record_drive

    cache = Path(args.cache_dir)
    cache.mkdir(parents=True, exist_ok=True)
    bag = cache / f"drive_{args.frames}_{w}x{h}"
    if not bag.exists():
        t = time.perf_counter()
        record_drive(bag, num_frames=args.frames, image_wh=(w, h), seed=0)
        print(f"recorded {bag} in {time.perf_counter() - t:.0f} s")
    bag_mb = sum(f.stat().st_size for f in bag.rglob("*") if f.is_file()) / 1e6
    default_map = load_topic_map()
    no_gt_map = cache / "topics_no_gt.yaml"
    no_gt_map.write_text("depth_gt: null\nbev_gt: null\n")

    t = time.perf_counter()
    scan_bag(bag, default_map)
    index_s = time.perf_counter() - t

    runs = []
    for label, topics in (("all topics (rgb, labels, depth GT, BEV GT)", None), ("training topics (rgb, labels)", no_gt_map)):
        for workers in (1, 2):
            best = None
            for _ in range(args.repeat):
                out = cache / "ex"
                shutil.rmtree(out, ignore_errors=True)
                t0, c0 = time.perf_counter(), os.times()
                res = extract([bag], out, topics=topics, workers=workers, progress=False, log=lambda *a: None)
                wall = time.perf_counter() - t0
                c1 = os.times()
                cpu = (c1.user - c0.user) + (c1.system - c0.system)
                if best is None or wall < best["wall_s"]:
                    best = {"topics": label, "workers": workers, "frames": res.num_frames, "wall_s": round(wall, 3),
                            "frames_per_s": round(res.num_frames / wall, 1), "cpu_s": round(cpu, 2)}
            runs.append(best)
            print(f"{label:45s} workers={workers}: {best['frames_per_s']:7.1f} frames/s ({best['wall_s']:.2f} s, cpu {best['cpu_s']} s)")
    shutil.rmtree(cache / "ex", ignore_errors=True)
    result = {
        "benchmark": "extract",
        "date": datetime.date.today().isoformat(),
        "machine": f"2-core CPU dev box ({platform.processor() or platform.machine()}, {os.cpu_count()} cpus visible, "
                   f"load avg {os.getloadavg()[0]:.1f} at the end)",
        "command": f".venv/bin/python benchmarks/bench_extract.py --frames {args.frames} --size {args.size}",
        "bag": {"frames": args.frames, "image_wh": [w, h], "storage": "MCAP + zstd chunks", "megabytes": round(bag_mb, 1)},
        "index_pass_s": round(index_s, 3),
        "runs": runs,
        "target_frames_per_s": 50,
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
