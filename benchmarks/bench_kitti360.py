"""Throughput and memory of ``skyeye kitti360-to-bag`` at 1408x376 (target >= 30 frames/s with --compressed, 2 cores).

The input is a KITTI-360-layout folder written by the test fixture generator
(tests/ros/kitti360/k360_fixture.py): ``--distinct`` simulator frames at 1408x376 with Gaussian pixel
noise (so the PNGs are about as large as real data_rect PNGs), reused cyclically up to ``--frames``
frames, every frame labelled, every 10th frame without a pose line (interpolated). Each configuration
runs in its own process (peak RSS from getrusage); reported: frames/s of the write phase and of the
whole command, bag size, peak RSS for two sequence lengths (memory must not grow with the length).

Run: ``flock /tmp/skyeye_heavy.lock timeout 900 .venv/bin/python benchmarks/bench_kitti360.py``
-> benchmarks/results/kitti360.json
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests" / "ros" / "kitti360"))

RESULTS = REPO / "benchmarks" / "results" / "kitti360.json"

_RUN = """
import json, resource, sys
from skyeye_ros.kitti360 import kitti360_to_bag
kw = json.loads(sys.argv[1])
s = kitti360_to_bag(log=lambda *a: None, **kw)
ru = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"frames_per_s": s["frames_per_s"], "seconds": s["seconds"], "written": s["written"],
                  "interpolated": s["interpolated"], "labelled": s["labelled"],
                  "cpu_ms_per_frame": round((ru.ru_utime + ru.ru_stime) * 1000 / max(s["written"], 1), 1),
                  "maxrss_mb": round(ru.ru_maxrss / 1024, 1)}))
"""


_EXTRACT = """
import json, resource, sys, time
from skyeye_core.data import ExtractConfig
from skyeye_ros.extract import extract
bag, out, w, h = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
t = time.perf_counter()
r = extract([bag], out, topics=sys.argv[5], config=ExtractConfig(size_wh=(w, h)), workers=2, progress=False,
            log=lambda *a: None)
wall = time.perf_counter() - t
ru = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"frames": r.num_frames, "wall_s": round(wall, 2), "frames_per_s": round(r.num_frames / wall, 1),
                  "cpu_ms_per_frame": round((ru.ru_utime + ru.ru_stime) * 1000 / r.num_frames, 1)}))
"""


def _dir_mb(p: Path) -> float:
    return sum(f.stat().st_size for f in p.rglob("*") if f.is_file()) / 1e6


def convert(root: Path, seq: str, out: Path, keep: bool = False, **kw) -> dict:
    shutil.rmtree(out, ignore_errors=True)
    args = {"root": str(root), "sequence": seq, "out": str(out), **kw}
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    t = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", _RUN, json.dumps(args)], cwd=REPO, env=env, check=True,
                         capture_output=True, text=True)
    r = json.loads(res.stdout.strip().splitlines()[-1])
    r["process_s"] = round(time.perf_counter() - t, 2)
    r["bag_mb"] = round(_dir_mb(out), 1)
    r["bag_mb_per_frame"] = round(r["bag_mb"] / max(r["written"], 1), 3)
    r["options"] = {k: v for k, v in kw.items()}
    if not keep:
        shutil.rmtree(out, ignore_errors=True)
    return r


def extract_run(bag: Path, out: Path, wh: tuple[int, int]) -> dict:
    shutil.rmtree(out, ignore_errors=True)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    res = subprocess.run([sys.executable, "-c", _EXTRACT, str(bag), str(out), str(wh[0]), str(wh[1]),
                          str(REPO / "msg_configs" / "kitti360.yaml")], cwd=REPO, env=env, check=True,
                         capture_output=True, text=True)
    r = json.loads(res.stdout.strip().splitlines()[-1])
    r["extract_mb"] = round(_dir_mb(out), 1)
    r["extract_mb_per_frame"] = round(r["extract_mb"] / max(r["frames"], 1), 3)
    r["loadavg"] = [round(v, 2) for v in os.getloadavg()]
    shutil.rmtree(out, ignore_errors=True)
    return r


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--distinct", type=int, default=10, help="simulator frames rendered (reused cyclically)")
    ap.add_argument("--noise", type=float, default=4.0, help="pixel noise sigma (PNG size like real images)")
    ap.add_argument("--cache-dir", default=str(Path(tempfile.gettempdir()) / "skyeye_bench_kitti360"))
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args()
    from k360_fixture import SEQ, write_fixture

    cache = Path(args.cache_dir)
    root = cache / f"KITTI-360_{args.frames}_{args.distinct}_{args.noise:g}"
    if not (root / "data_poses").is_dir():
        shutil.rmtree(root, ignore_errors=True)
        t = time.perf_counter()
        posed = [f for f in range(args.frames) if f % 10 != 5]
        write_fixture(root, num_frames=args.distinct, size_wh=(1408, 376), posed=posed, labelled=range(args.frames),
                      bev_frames=(), noise=args.noise, repeat_to=args.frames)
        print(f"wrote {root} in {time.perf_counter() - t:.0f} s", flush=True)
    pngs = sorted((root / "data_2d_raw" / SEQ / "image_00" / "data_rect").glob("*.png"))
    png_mb = sum(p.stat().st_size for p in pngs) / len(pngs) / 1e6
    out = cache / "bag"
    half = (0, args.frames // 2)
    configs = [
        ("compressed_2_workers", {"compressed": True, "workers": 2}),
        ("compressed_1_worker", {"compressed": True, "workers": 1}),
        ("raw_rgb8_2_workers", {"compressed": False, "workers": 2}),
        ("compressed_704x192_2_workers", {"compressed": True, "workers": 2, "size_wh": [704, 192]}),
        ("compressed_2_workers_half_length", {"compressed": True, "workers": 2, "frames": list(half)}),
    ]
    runs = {}
    for name, kw in configs:
        kw = dict(kw)
        if "frames" in kw:
            kw["frames"] = f"{kw['frames'][0]}:{kw['frames'][1]}"
        r = convert(root, SEQ, out, **kw)
        r["loadavg"] = [round(v, 2) for v in os.getloadavg()]
        runs[name] = r
        print(name, json.dumps(r), flush=True)
    convert(root, SEQ, out, keep=True, compressed=True, workers=2)
    extracts = {}
    for wh in ((704, 192), (1408, 384)):
        extracts[f"{wh[0]}x{wh[1]}"] = extract_run(out, cache / "ex", wh)
        print("extract", wh, json.dumps(extracts[f"{wh[0]}x{wh[1]}"]), flush=True)
    shutil.rmtree(out, ignore_errors=True)
    rep = {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": f"2-core CPU dev box ({platform.processor() or platform.machine()}, {os.cpu_count()} cpus)",
        "command": "skyeye kitti360-to-bag ROOT --sequence SEQ --out BAG [--compressed] [--size WxH]",
        "input": {"frames": args.frames, "distinct_rendered": args.distinct, "size": "1408x376", "noise_sigma": args.noise,
                  "mean_png_mb": round(png_mb, 3), "labelled": "all", "unposed_every": 10},
        "target_frames_per_s": 30, "runs": runs,
        "extract_of_the_compressed_bag": extracts, "loadavg_end": [round(v, 2) for v in os.getloadavg()],
    }
    Path(args.out).write_text(json.dumps(rep, indent=1) + "\n")
    print(f"-> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
