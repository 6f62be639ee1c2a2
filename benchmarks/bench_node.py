"""End-to-end speed of the skyeye_bev node: latency, throughput, node overhead, peak RSS.

The node runs as the real console script (``skyeye_bev_node``) in a child process, fed by a
camera-driver stand-in in this process (rgb8 Image + CameraInfo stamped with the wall clock);
each scenario gets a fresh node process. Measured:

* end-to-end latency: image stamp -> semantic grid received here (p50/p95/max);
* throughput: semantic grids per second while the camera publishes at ``rate_hz``;
* from the node's /diagnostics: stamp -> publish latency, ``OnnxBevModel.run`` time and the node's
  own overhead (conversion + CameraInfo match + resize + grid/colour encoding + publish), p50/p95;
  frames dropped (busy: replaced while the model ran; stale: out of order);
* peak RSS of the node process (VmHWM);
* the overhead parts in isolation (no DDS), at the same sizes.

Model: the ``lite`` random-init export (``skyeye export --random-init --profile lite``), exported
once into --cache-dir; with --known-answer (or when the exporter is missing) the ~100 ms
known-answer model of tests/ros/node/node_models.py instead (the JSON says which).

Run: ``.venv/bin/python benchmarks/bench_node.py`` -> benchmarks/results/node.json
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import queue
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests" / "ros" / "node"))  # the known-answer model builder

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(101 + os.getpid() % 100))

RESULTS = REPO / "benchmarks" / "results" / "node.json"


def get_model(args) -> tuple[Path, str]:
    cache = Path(args.cache_dir)
    cache.mkdir(parents=True, exist_ok=True)
    have_exporter = (REPO / "skyeye_core" / "export" / "onnx_export.py").exists()
    if args.model:
        return Path(args.model), "given"
    if not args.known_answer and have_exporter:
        path = cache / "lite-random.onnx"
        if not path.exists():
            print("exporting the lite random-init model (about 30 s) ...", flush=True)
            code = ("import torch; torch.set_num_threads(1); from skyeye_core.export.onnx_export import export; "
                    f"export(None, {str(path)!r}, profile='lite', random_init=True)")
            subprocess.run([sys.executable, "-c", code], cwd=REPO, check=True, env=dict(os.environ, OMP_NUM_THREADS="1"))
        return path, "lite random-init export"
    from node_models import make_slow_model

    path, ms = make_slow_model(cache / "known-slow.onnx", target_ms=100.0, image_wh=(704, 192))
    return path, f"known-answer slow model (~{ms:.0f} ms, tiny grid; the lite export was not available)"


def node_command() -> list[str]:
    exe = shutil.which("skyeye_bev_node", path=os.path.dirname(sys.executable))
    return [exe] if exe else [sys.executable, "-m", "skyeye_ros.node.main"]


def peak_rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def pct(values, q) -> float:
    return round(float(np.percentile(values, q)), 2) if len(values) else float("nan")


def run_scenario(ctx, model: Path, name: str, wh: tuple[int, int], rate_hz: float, duration_s: float,
                 num_threads: int, warmup_s: float = 3.0) -> dict:
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import OccupancyGrid
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import CameraInfo, Image

    from skyeye_core.export.onnx_export import default_intrinsics
    from skyeye_ros import convert

    ns = f"/bench_{name}"
    proc = subprocess.Popen(
        node_command() + ["--ros-args", "-p", f"model:={model}", "-p", f"num_threads:={num_threads}",
                          "-p", "prefer_gpu:=false", "-r", f"__ns:={ns}"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    node = Node("bench_camera", namespace=ns, context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    grids: queue.Queue[tuple[int, int]] = queue.Queue()
    diags: list[dict] = []

    def on_grid(msg):
        grids.put((convert.stamp_to_ns(msg.header.stamp), time.time_ns()))

    def on_diag(msg):
        for st in msg.status:
            if st.hardware_id == f"{ns}/skyeye_bev":
                diags.append({kv.key: kv.value for kv in st.values})

    node.create_subscription(OccupancyGrid, "bev/semantic_grid", on_grid,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.VOLATILE))
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    pub_img = node.create_publisher(Image, "image", QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    pub_info = node.create_publisher(CameraInfo, "camera_info", QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (wh[1], wh[0], 3), dtype=np.uint8)
    fields = convert.numpy_to_image_fields(rgb, "rgb8")
    K = default_intrinsics(wh)

    def spin_for(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.005)

    def publish(now_ns: int):
        img = convert.fill_image_msg(Image(), fields)
        sec, nsec = convert.ns_to_sec_nanosec(now_ns)
        img.header.stamp.sec, img.header.stamp.nanosec = sec, nsec
        img.header.frame_id = "camera_optical_frame"
        info = CameraInfo(width=wh[0], height=wh[1], distortion_model="plumb_bob", d=[0.0] * 5,
                          k=K.ravel().tolist(), r=np.eye(3).ravel().tolist(),
                          p=np.hstack([K, np.zeros((3, 1))]).ravel().tolist())
        info.header = img.header
        pub_info.publish(info)
        pub_img.publish(img)

    try:
        end = time.monotonic() + 60.0
        while pub_img.get_subscription_count() < 1 and time.monotonic() < end and proc.poll() is None:
            spin_for(0.05)
        if pub_img.get_subscription_count() < 1:
            raise RuntimeError(f"node did not come up: {proc.stderr.read() if proc.poll() is not None else ''}")
        # Warm-up (first ONNX Runtime runs are slow); then measure.
        t_end = time.monotonic() + warmup_s
        while time.monotonic() < t_end:
            publish(time.time_ns())
            spin_for(1.0 / rate_hz)
        spin_for(1.0)
        while not grids.empty():
            grids.get()
        sent = 0
        t0 = time.monotonic()
        next_t = t0
        while time.monotonic() - t0 < duration_s:
            publish(time.time_ns())
            sent += 1
            next_t += 1.0 / rate_hz
            spin_for(max(0.0, next_t - time.monotonic()))
        measured_s = time.monotonic() - t0
        spin_for(1.5)  # let the last frame finish and a diagnostics report arrive
        got = []
        while not grids.empty():
            got.append(grids.get())
        lat_ms = [(r - s) / 1e6 for s, r in got]
        d = diags[-1] if diags else {}
        rss = peak_rss_mb(proc.pid)
        res = {
            "input_wh": list(wh), "rate_hz": rate_hz, "duration_s": round(measured_s, 2), "num_threads": num_threads,
            "frames_sent": sent, "grids_received": len(got),
            "throughput_hz": round(len(got) / measured_s, 2),
            "e2e_latency_ms": {"p50": pct(lat_ms, 50), "p95": pct(lat_ms, 95), "max": round(max(lat_ms), 2) if lat_ms else None},
            "node_diagnostics": {k: d.get(k) for k in (
                "frames_received", "input_rate_hz", "latency_p50_ms", "latency_p95_ms", "inference_p50_ms", "inference_p95_ms", "node_overhead_p50_ms",
                "node_overhead_p95_ms", "node_overhead_cpu_p50_ms", "node_overhead_cpu_p95_ms", "frames_dropped_busy", "frames_dropped_stale", "frames_rejected", "frames_published", "provider")},
            "node_peak_rss_mb": round(rss, 1),
        }
        print(f"{name}: {json.dumps(res)}", flush=True)
        return res
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown(timeout_sec=1.0)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()


def overhead_parts(model: Path) -> dict:
    """The node's per-frame work apart from the model, in this process without DDS (ms, median of 30)."""
    import onnx
    from builtin_interfaces.msg import Time
    from sensor_msgs.msg import Image

    from skyeye_core.export.metadata import METADATA_KEY, ModelMetadata
    from skyeye_core.export.onnx_export import default_intrinsics
    from skyeye_ros import convert
    from skyeye_ros.node.grid_publish import GridEncoder
    from skyeye_ros.node.inputs import frame_from_image
    from skyeye_ros.node.params import PARAM_SPECS, params_from_values
    from skyeye_ros.node.preprocess import prepare_input

    meta = ModelMetadata.from_json({p.key: p.value for p in onnx.load(str(model), load_external_data=False).metadata_props}[METADATA_KEY])
    values = {s.name: s.default for s in PARAM_SPECS}
    values["model"] = str(model)
    enc = GridEncoder(meta, params_from_values(values))
    Z, X = meta.grid.bev_shape_zx
    rng = np.random.default_rng(0)
    classes = rng.integers(0, len(meta.class_names), (Z, X), dtype=np.uint8)
    conf = rng.random((Z, X), dtype=np.float32)

    def med(fn, n=30):
        fn()
        ts = []
        for _ in range(n):
            t = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t)
        return round(float(np.median(ts)) * 1e3, 3)

    out = {"grid_zx": [Z, X]}
    for wh in (tuple(meta.image_wh), (2 * meta.image_wh[0], 2 * meta.image_wh[1])):
        rgb = rng.integers(0, 256, (wh[1], wh[0], 3), dtype=np.uint8)
        msg = convert.fill_image_msg(Image(), convert.numpy_to_image_fields(rgb, "rgb8"))
        msg.header.frame_id = "cam"
        K = default_intrinsics(wh)
        key = f"{wh[0]}x{wh[1]}"
        out[f"image_msg_to_frame_{key}_ms"] = med(lambda msg=msg: frame_from_image(msg, "image"))
        out[f"resize_to_model_{key}_ms"] = med(lambda rgb=rgb, K=K: prepare_input(rgb, K, meta.image_wh))
    out["encode_semantic_cost_color_ms"] = med(lambda: enc.encode(classes, conf, Time(), "cam"))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", help="an exported SkyEye .onnx (default: the lite random-init export)")
    ap.add_argument("--known-answer", action="store_true", help="use the ~100 ms known-answer model")
    ap.add_argument("--cache-dir", default="/tmp/skyeye_bench_node", help="where exported models are kept")
    ap.add_argument("--duration", type=float, default=12.0, help="seconds measured per scenario")
    ap.add_argument("--num-threads", type=int, default=1, help="node num_threads (ONNX Runtime intra-op)")
    ap.add_argument("--only", help="comma-separated scenario tags (native30, native5, double30, native30t2)")
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args()

    import rclpy
    from rclpy.context import Context

    model, model_kind = get_model(args)
    from skyeye_core.export.runtime import OnnxBevModel

    bare = OnnxBevModel(model, num_threads=1, prefer_gpu=False)
    md = bare.metadata
    mw, mh = md.image_wh
    from skyeye_core.export.onnx_export import default_intrinsics

    img = np.random.default_rng(0).integers(0, 256, (mh, mw, 3), dtype=np.uint8)
    bare.run(img, default_intrinsics((mw, mh)))
    run_ms = []
    for _ in range(10):
        t = time.perf_counter()
        bare.run(img, default_intrinsics((mw, mh)))
        run_ms.append((time.perf_counter() - t) * 1e3)
    del bare
    load_before = os.getloadavg()
    ctx = Context()
    rclpy.init(context=ctx)
    plan = [
        ("native30", f"{mw}x{mh}_30hz", (mw, mh), 30.0, args.num_threads),
        ("native5", f"{mw}x{mh}_5hz", (mw, mh), 5.0, args.num_threads),
        ("double30", f"{2 * mw}x{2 * mh}_30hz", (2 * mw, 2 * mh), 30.0, args.num_threads),
        ("native30t2", f"{mw}x{mh}_30hz_threads2", (mw, mh), 30.0, 2),
    ]
    only = set(args.only.split(",")) if args.only else None
    scenarios = {}
    try:
        for tag, key, wh, rate, threads in plan:
            if only is None or tag in only:
                scenarios[key] = run_scenario(ctx, model, tag, wh, rate, args.duration, threads)
    finally:
        rclpy.try_shutdown(context=ctx)
    result = {
        "benchmark": "skyeye_bev node end to end",
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "machine": f"2-core CPU dev box (shared), {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs",
        "python": platform.python_version(),
        "model": str(model), "model_kind": model_kind, "profile": md.profile, "model_input_wh": [mw, mh],
        "grid_zx": list(md.grid.bev_shape_zx),
        "model_run_alone_ms_1thread": {"p50": pct(run_ms, 50), "min": round(min(run_ms), 2)},
        "load_average_1min": {"before": round(load_before[0], 2), "after": round(os.getloadavg()[0], 2)},
        "scenarios": scenarios,
        "overhead_parts_no_dds": overhead_parts(model),
        "targets": {"node_overhead_ms_at_704x192": 5.0, "node_peak_rss_mb_lite": 1536.0},
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(result, indent=2) + "\n")
    os.replace(tmp, out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
