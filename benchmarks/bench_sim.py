"""Synthetic world speed: render frames/s at 704x192 and 1408x384, full ``skyeye simulate`` throughput, peak memory.

Measured on the default town (seed 0):
* world generation time (seconds, once per process; cached afterwards);
* ``render_frame`` alone (ray casting, shading, BEV GT) over ``--frames`` frames of a drive,
  at 704x192 (target >= 5 frames/s on 2 cores) and 1408x384;
* the whole ``skyeye simulate`` (render + encode + MCAP write) in a subprocess, rgb8/32FC1 and
  jpeg/16UC1: frames/s of its frame loop (``fps``), of the whole command including imports and
  world generation, and the subprocess's peak resident memory (``ru_maxrss``).
Wall-clock numbers depend on the machine's load (it is shared); CPU-time numbers
(``cpu_ms_median``, this process only) are what one idle core would give.

Run: ``.venv/bin/python benchmarks/bench_sim.py`` -> benchmarks/results/sim.json
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

RESULTS = REPO / "benchmarks" / "results" / "sim.json"


def _render_fps(seed: int, wh: tuple[int, int], frames: int) -> dict:
    from skyeye_core.sim import generate_world, simulate_drive

    t0 = time.perf_counter()
    world = generate_world(seed)
    gen_s = time.perf_counter() - t0
    drive = simulate_drive(seed, frames * 3, wh, world=world)
    drive.render(0)  # warm caches (FOV mask, ray tables)
    times, cpu = [], []
    for i in range(frames):
        t, c = time.perf_counter(), time.process_time()
        drive.render(3 * i)  # spread over the drive: streets, corners, intersections
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    total = sum(times)
    times.sort()
    cpu.sort()
    return {"size": f"{wh[0]}x{wh[1]}", "frames": frames, "world_generation_s": round(gen_s, 3),
            "fps_mean": round(frames / total, 2), "ms_median": round(1000 * times[len(times) // 2], 1),
            "ms_p90": round(1000 * times[int(0.9 * (len(times) - 1))], 1), "cpu_ms_median": round(1000 * cpu[len(cpu) // 2], 1),
            "cpu_fps": round(1.0 / max(cpu[len(cpu) // 2], 1e-9), 2)}


def _simulate_run(wh: tuple[int, int], frames: int, compressed: bool, tmp: Path) -> dict:
    out = tmp / f"bag_{wh[0]}x{wh[1]}_{'jpeg' if compressed else 'raw'}"
    argv = ["simulate", "--out", str(out), "--frames", str(frames), "--size", f"{wh[0]}x{wh[1]}", "--seed", "0",
            "--quiet", "--overwrite"] + (["--compressed", "--depth-format", "16UC1"] if compressed else [])
    # The child reports its own peak RSS, so each run gets its own number.
    code = ("import json, resource, sys; from skyeye_ros.cli import main; rc = main(json.loads(sys.argv[1])); "
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr); sys.exit(rc)")
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code, json.dumps(argv)], check=True, cwd=REPO, capture_output=True, text=True,
                          env={**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
    wall = time.perf_counter() - t
    peak_kb = int(proc.stderr.strip().splitlines()[-1])
    loop_fps = json.loads(proc.stdout.strip().splitlines()[-1])["frames_per_s"]
    size = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
    return {"size": f"{wh[0]}x{wh[1]}", "frames": frames, "compressed": compressed,
            "depth_format": "16UC1" if compressed else "32FC1", "wall_s": round(wall, 2),
            "fps": loop_fps, "fps_including_startup": round(frames / wall, 2), "bag_mb": round(size / 1e6, 2),
            "peak_rss_mb": round(peak_kb / 1024, 1)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=30, help="frames per render measurement")
    ap.add_argument("--sim-frames", type=int, default=60, help="frames per skyeye simulate run")
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args()
    result = {"benchmark": "sim", "date": datetime.date.today().isoformat(), "machine": "2-core CPU dev box",
              "platform": platform.platform(), "cpus": os.cpu_count(), "load_avg_1m_start": round(os.getloadavg()[0], 2),
              "render": [], "simulate": []}
    for wh in ((704, 192), (1408, 384)):
        r = _render_fps(0, wh, args.frames)
        print(json.dumps(r))
        result["render"].append(r)
    with tempfile.TemporaryDirectory(prefix="skyeye_bench_sim_") as tmp:
        for wh, compressed in (((1408, 384), False), ((704, 192), False), ((704, 192), True)):
            r = _simulate_run(wh, args.sim_frames, compressed, Path(tmp))
            print(json.dumps(r))
            result["simulate"].append(r)
    result["load_avg_1m_end"] = round(os.getloadavg()[0], 2)
    result["target_render_fps_704x192"] = 5.0
    result["meets_target"] = result["render"][0]["fps_mean"] >= 5.0
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
