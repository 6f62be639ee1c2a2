"""Soak of the skyeye_bev node: N frames (default 5000) as fast as it keeps up, a bad frame every 50th.

The node (``SkyEyeBevNode``, default parameters, best-effort camera subscriptions) and a camera-driver stand-in
run in this process on one rclpy context, over real Fast DDS (localhost). Frame k is sent once frame k-1 is
done: a good frame when its ``bev/semantic_grid`` has arrived, a bad one when the node's counters show it
rejected or dropped (so ``busy`` drops stay 0 and every bad frame lands in the counter of its kind). Every
``bad_every``-th frame is bad, the kinds in turn:

===================  ==========================================  =========================
kind                 what is wrong                               expected counter
===================  ==========================================  =========================
``truncated``        ``Image.data`` half of ``step * height``    ``rejected_image``
``encoding``         ``Image.encoding`` ``bayer_rggb8``          ``rejected_image``
``size``             image half the CameraInfo's size            ``rejected_size_mismatch``
``nan_intrinsics``   CameraInfo ``K[0]`` (fx) is NaN             ``rejected_camera_info``
``out_of_order``     stamp 50 ms before the previous frame's     ``frames_dropped_stale``
===================  ==========================================  =========================

Checked: the node stays alive (its worker thread too) and answers every good frame (a grid with the frame's
stamp); resident memory of the process (node + driver, ``VmRSS``) after the warm-up (the first 10 % of frames,
at least 50) grows by less than 10 MB; the counters of the node's last ``/diagnostics`` report add up to the
frames sent (``frames_received == sent == frames_published + frames_dropped``, each kind in its counter).

Run (heavy: on idle cores, under the machine-wide lock)::

    flock /tmp/skyeye_heavy.lock timeout 3h .venv/bin/python benchmarks/bench_soak.py --frames 5000

-> ``benchmarks/results/soak.json``. ``run_soak`` is also what tests/ros/node/test_node_soak.py runs (120 frames).
"""

from __future__ import annotations

import argparse
import datetime
import gc
import json
import os
import platform
import sys
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(101 + os.getpid() % 100))

RESULTS = REPO / "benchmarks" / "results" / "soak.json"
DEFAULT_MODEL = REPO / "models" / "skyeye_lite.onnx"
BAD_KINDS = ("truncated", "encoding", "size", "nan_intrinsics", "out_of_order")
EXPECTED_COUNTER = {"truncated": "rejected_image", "encoding": "rejected_image", "size": "rejected_size_mismatch",
                    "nan_intrinsics": "rejected_camera_info", "out_of_order": "frames_dropped_stale"}
RSS_LIMIT_MB = 10.0


def rss_mb() -> float:
    """Resident set size of this process (``VmRSS``), MB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def frame_kind(index: int, bad_every: int) -> str:
    """``good`` or the bad kind of frame ``index`` (0-based): every ``bad_every``-th frame is bad, kinds in turn."""
    if bad_every <= 0 or (index + 1) % bad_every:
        return "good"
    return BAD_KINDS[((index + 1) // bad_every - 1) % len(BAD_KINDS)]


class _Driver:
    """Camera-driver stand-in and consumer: publishes Image + CameraInfo, collects grid stamps and diagnostics."""

    def __init__(self, ctx, ns: str, node_fqn: str) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import OccupancyGrid
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import CameraInfo, Image

        self.node = Node("soak_driver", namespace=ns, context=ctx)
        cam_qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
        self.pub_image = self.node.create_publisher(Image, "image", cam_qos)
        self.pub_info = self.node.create_publisher(CameraInfo, "camera_info", cam_qos)
        self.lock = threading.Lock()
        self.grid_stamps: set[int] = set()
        self.grid_event = threading.Event()
        self.diag: dict[str, str] = {}
        self.diag_count = 0
        self.node_fqn = node_fqn
        grid_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.subs = [self.node.create_subscription(OccupancyGrid, "bev/semantic_grid", self._on_grid, grid_qos),
                     self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, QoSProfile(depth=10))]

    def _on_grid(self, msg) -> None:
        with self.lock:
            self.grid_stamps.add(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        self.grid_event.set()

    def _on_diag(self, msg) -> None:
        for st in msg.status:
            if st.hardware_id == self.node_fqn and st.name.endswith(": bev inference"):
                with self.lock:
                    self.diag = {kv.key: kv.value for kv in st.values}
                    self.diag_count += 1

    def has_grid(self, stamp_ns: int) -> bool:
        with self.lock:
            return stamp_ns in self.grid_stamps

    def connected(self) -> bool:
        return (self.pub_image.get_subscription_count() >= 1 and self.pub_info.get_subscription_count() >= 1
                and all(s.get_publisher_count() >= 1 for s in self.subs))


def _wait(pred, timeout_s: float, poll_s: float = 0.001) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(poll_s)
    return pred()


def _metadata(model):
    """The SkyEye ``ModelMetadata`` of an .onnx file (without building a session)."""
    import onnx

    from skyeye_core.export.metadata import METADATA_KEY, ModelMetadata

    props = {p.key: p.value for p in onnx.load(str(model), load_external_data=False).metadata_props}
    return ModelMetadata.from_json(props[METADATA_KEY])


def _messages(kind: str, rgb: np.ndarray, K: np.ndarray, stamp_ns: int):
    """(Image, CameraInfo) of one frame of ``kind``."""
    from builtin_interfaces.msg import Time
    from sensor_msgs.msg import CameraInfo, Image

    t = Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
    h, w = rgb.shape[:2]
    k = np.asarray(K, dtype=np.float64).copy()
    img_rgb, encoding = rgb, "rgb8"
    if kind == "size":
        img_rgb = np.ascontiguousarray(rgb[::2, ::2])
    elif kind == "encoding":
        encoding = "bayer_rggb8"
    elif kind == "nan_intrinsics":
        k[0, 0] = float("nan")
    data = img_rgb.tobytes()
    ih, iw = img_rgb.shape[:2]
    step = iw * 3
    if kind == "truncated":
        data = data[: len(data) // 2]
    img = Image(height=ih, width=iw, encoding=encoding, is_bigendian=0, step=step, data=data)
    img.header.stamp, img.header.frame_id = t, "camera_optical_frame"
    P = np.zeros((3, 4))
    P[:, :3] = k
    info = CameraInfo(width=w, height=h, distortion_model="plumb_bob", d=[0.0] * 5, k=k.ravel().tolist(),
                      r=np.eye(3).ravel().tolist(), p=P.ravel().tolist())
    info.header.stamp, info.header.frame_id = t, "camera_optical_frame"
    return img, info


def run_soak(model: str | Path, frames: int = 5000, bad_every: int = 50, num_threads: int = 1,
             frame_timeout_s: float = 30.0, log=print) -> dict:
    """Run the soak (module docstring) and return its report; ``report["ok"]`` says whether every check held."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from skyeye_core.model.config import default_intrinsics
    from skyeye_ros.node.bev_node import SkyEyeBevNode

    md = _metadata(model)
    w, h = md.image_wh
    K = default_intrinsics((w, h))
    rng = np.random.default_rng(0)
    images = [rng.integers(0, 256, (h, w, 3), dtype=np.uint8) for _ in range(4)]
    warmup = min(frames, max(50, frames // 10))
    ns = f"/soak_{os.getpid()}"
    ctx = Context()
    rclpy.init(context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    stop = threading.Event()

    errors: list[str] = []

    def spin() -> None:  # an exception escaping a callback would end the executor: recorded, the soak stops
        try:
            while not stop.is_set() and ctx.ok():
                executor.spin_once(timeout_sec=0.05)
        except Exception as exc:  # noqa: BLE001
            errors.append(f"{type(exc).__name__}: {exc}")
            stop.set()

    params = {"model": str(model), "num_threads": int(num_threads), "diagnostics_period_s": 0.5, "prefer_gpu": False}
    node = SkyEyeBevNode(namespace=ns, context=ctx,
                         parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    executor.add_node(node)
    spinner = threading.Thread(target=spin, name="soak-executor", daemon=True)
    spinner.start()
    report: dict = {"model": str(model), "frames": frames, "bad_every": bad_every, "warmup_frames": warmup,
                    "image_wh": [w, h], "num_threads": num_threads}
    try:
        if not node.start():
            raise RuntimeError("the node failed to configure/activate (see its log)")
        drv = _Driver(ctx, ns, node.get_fully_qualified_name())
        executor.add_node(drv.node)
        if not _wait(drv.connected, 30.0, 0.02):
            raise RuntimeError("driver and node did not discover each other within 30 s")
        stats = node.stats
        sent = {"good": 0, **{k: 0 for k in BAD_KINDS}}
        unanswered: list[int] = []
        not_received = 0
        rss: list[tuple[int, float]] = []
        prev_ns = 0
        t_start = time.monotonic()
        for i in range(frames):
            if stop.is_set():
                log(f"soak: the executor stopped at frame {i}: {errors}")
                break
            kind = frame_kind(i, bad_every)
            stamp_ns = max(time.time_ns(), prev_ns + 1_000_000)
            if kind == "out_of_order":
                stamp_ns = prev_ns - 50_000_000
            else:
                prev_ns = stamp_ns
            img, info = _messages(kind, images[i % len(images)], K, stamp_ns)
            received_before = stats.received
            drv.pub_info.publish(info)
            drv.pub_image.publish(img)
            sent[kind] += 1
            if not _wait(lambda n=received_before: stats.received > n, frame_timeout_s):
                not_received += 1
                continue
            if kind == "good":
                if not _wait(lambda s=stamp_ns: drv.has_grid(s), frame_timeout_s):
                    unanswered.append(i)
            if not _wait(stats.accounted, frame_timeout_s):
                log(f"soak: frame {i} still in flight after {frame_timeout_s:.0f} s")
            if i + 1 == warmup or (i + 1) % 100 == 0 or i + 1 == frames:
                gc.collect()
                rss.append((i + 1, round(rss_mb(), 2)))
            if (i + 1) % 500 == 0:
                log(f"soak: {i + 1}/{frames} frames, {(i + 1) / (time.monotonic() - t_start):.1f} frames/s, "
                    f"RSS {rss[-1][1]:.1f} MB, load {os.getloadavg()[0]:.2f}")
        wall_s = time.monotonic() - t_start
        total = sum(sent.values())
        n0 = drv.diag_count
        # The node's own report: the first /diagnostics after the last frame that shows all of them.
        _wait(lambda: drv.diag_count > n0 and int(drv.diag.get("frames_received", -1)) >= total - not_received
              and drv.diag.get("frames_in_flight") == "0", 10.0, 0.02)
        with drv.lock:
            diag = {k: v for k, v in drv.diag.items()}
        counters = {k: int(v) for k, v in diag.items() if k.startswith(("frames_", "rejected_")) and v.lstrip("-").isdigit()}
        expected: dict[str, int] = {"frames_published": sent["good"]}
        for kind in BAD_KINDS:
            expected[EXPECTED_COUNTER[kind]] = expected.get(EXPECTED_COUNTER[kind], 0) + sent[kind]
        base = next((mb for n, mb in rss if n == warmup), rss[0][1] if rss else float("nan"))
        after = [mb for n, mb in rss if n >= warmup]
        growth = (after[-1] - base) if after else float("nan")
        peak_growth = (max(after) - base) if after else float("nan")
        checks = {
            "node_alive": bool(node._worker is not None and node._worker.alive and not errors),
            "every_good_frame_answered": not unanswered and not not_received,
            "rss_growth_below_10mb": bool(growth < RSS_LIMIT_MB),
            "counters_add_up": bool(counters.get("frames_received") == total
                                    and counters.get("frames_published", 0) + counters.get("frames_dropped", 0) == total
                                    and counters.get("frames_in_flight") == 0),
            "each_bad_kind_in_its_counter": all(counters.get(k) == v for k, v in expected.items())
                                             and counters.get("frames_dropped_busy") == 0,
        }
        report.update(
            executor_errors=errors, sent=sent, sent_total=total, not_received=not_received, unanswered_good_frames=unanswered[:20],
            wall_s=round(wall_s, 2), frames_per_s=round(total / wall_s, 2) if wall_s > 0 else None,
            counters=counters, expected_counters=expected,
            latency_ms={k: float(diag[k]) for k in ("latency_p50_ms", "latency_p95_ms", "inference_p50_ms",
                                                     "inference_p95_ms") if k in diag},
            rss_mb={"after_warmup": base, "end": after[-1] if after else None, "growth": round(growth, 2),
                    "peak_growth": round(peak_growth, 2), "limit": RSS_LIMIT_MB, "samples": rss},
            checks=checks, ok=all(checks.values()),
        )
        executor.remove_node(drv.node)
        drv.node.destroy_node()
    finally:
        stop.set()
        spinner.join(timeout=5.0)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        executor.shutdown(timeout_sec=1.0)
    return report


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=str(DEFAULT_MODEL), help="the .onnx the node runs (default: the shipped lite)")
    ap.add_argument("--frames", type=int, default=5000, help="frames to send (default 5000)")
    ap.add_argument("--bad-every", type=int, default=50, help="every N-th frame is bad (default 50)")
    ap.add_argument("--num-threads", type=int, default=1, help="node num_threads (ONNX Runtime intra-op)")
    ap.add_argument("--out", default=str(RESULTS), help="JSON report (default benchmarks/results/soak.json)")
    args = ap.parse_args(argv)
    load_before = os.getloadavg()
    report = run_soak(args.model, frames=args.frames, bad_every=args.bad_every, num_threads=args.num_threads)
    report.update(date=datetime.date.today().isoformat(), machine=platform.processor() or platform.machine(),
                  cpus=os.cpu_count(), loadavg_before=[round(x, 2) for x in load_before],
                  loadavg_after=[round(x, 2) for x in os.getloadavg()], command=" ".join(sys.argv))
    out = Path(args.out)
    tmp = out.with_name(out.name + ".partial")
    tmp.write_text(json.dumps(report, indent=1) + "\n")
    tmp.replace(out)
    print(json.dumps({k: report[k] for k in ("sent_total", "frames_per_s", "rss_mb", "checks", "ok")}, indent=1))
    print(f"wrote {out}")
    return 0 if report["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
