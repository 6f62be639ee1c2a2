"""``--through-node``: play a bag into a live ``skyeye_bev_node`` over real DDS and record what it publishes.

The node runs as a child process (the installed console script, else ``python -m skyeye_ros.node.main``) with
the replay's node parameter file, ``model``, ``image_transport`` and ``num_threads``, in its own namespace
``/skyeye_replay_<pid>`` and its own ``ROS_DOMAIN_ID`` (101..200, or ``SKYEYE_REPLAY_DOMAIN_ID``), discovery on
localhost. This module is the one place outside ``skyeye_ros/node`` that imports rclpy, and only inside
:func:`play_through_node` (offline replay never loads it).

Sequence: wait until the node subscribes to the image and CameraInfo topics (the node exiting or not subscribing
within ``timeout_s`` is an InputError naming the last line of its log); warm up by sending the first frame once a
second until its ``bev/semantic_grid`` arrives (the first inference of a session is slow; none within
``timeout_s`` = "the node never answered"); then publish every frame's CameraInfo and image, serialised as in
the bag, at the recorded rate (frame k at ``t0 + (stamp_k - stamp_0) / rate``), and record every output message
raw. A frame whose semantic grid never arrives counts as dropped (the node keeps only the newest frame, so it
drops frames when inference is slower than the camera).
"""

from __future__ import annotations

import os
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skyeye_core.errors import InputError

from .grids import COLOR_TOPIC, OCCUPANCY_TOPIC, SEMANTIC_TOPIC
from .inputs import ReplayInputs, iter_frames

__all__ = ["LiveResult", "play_through_node", "node_command", "replay_domain_id"]


@dataclass
class LiveResult:
    """What the node published during playback.

    Attributes:
        outputs: ``{stamp_ns: {bag topic: CDR bytes}}`` (bag topics ``/bev/semantic_grid`` ...).
        latency_ms: ``{stamp_ns: ms}`` from publishing the image to receiving its semantic grid.
        published: frames published (warm-up not counted); ``dropped`` = published frames without a grid.
        wall_s: playback wall time; ``node_log``: the tail of the node's log.
    """

    outputs: dict[int, dict[str, bytes]] = field(default_factory=dict)
    latency_ms: dict[int, float] = field(default_factory=dict)
    published: int = 0
    dropped: int = 0
    wall_s: float = 0.0
    node_log: str = ""


def node_command() -> list[str]:
    """The ``skyeye_bev_node`` console script next to this Python, else ``python -m skyeye_ros.node.main``."""
    exe = shutil.which("skyeye_bev_node", path=os.path.dirname(sys.executable))
    return [exe] if exe else [sys.executable, "-m", "skyeye_ros.node.main"]


def replay_domain_id() -> int:
    """ROS domain of a replay: ``SKYEYE_REPLAY_DOMAIN_ID`` or 101 + pid % 100 (tests use 1..100)."""
    env = os.environ.get("SKYEYE_REPLAY_DOMAIN_ID")
    return int(env) if env else 101 + os.getpid() % 100


def _stamp_of_cdr(raw: bytes) -> int:
    """``header.stamp`` of a CDR-serialised message whose first field is a std_msgs/Header."""
    little = raw[1] & 1
    sec, nsec = struct.unpack_from("<iI" if little else ">iI", raw, 4)
    return int(sec) * 1_000_000_000 + int(nsec)


def _tail(path: Path, lines: int = 15) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").strip().splitlines()[-lines:])
    except OSError:
        return ""


def _last_line(text: str) -> str:
    return text.strip().splitlines()[-1] if text.strip() else "(no output)"


class _Recorder:
    """Collects raw output messages by stamp (called on the executor thread)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.outputs: dict[int, dict[str, bytes]] = {}
        self.arrival: dict[int, float] = {}

    def callback(self, topic: str):
        def on_msg(raw: bytes) -> None:
            now = time.monotonic()
            stamp = _stamp_of_cdr(raw)
            with self.lock:
                self.outputs.setdefault(stamp, {})[topic] = bytes(raw)
                if topic == SEMANTIC_TOPIC:
                    self.arrival[stamp] = now
        return on_msg

    def clear(self) -> None:
        with self.lock:
            self.outputs.clear()
            self.arrival.clear()

    def has(self, stamp: int) -> bool:
        with self.lock:
            return stamp in self.arrival


def _wait(pred, timeout_s: float, proc: subprocess.Popen, poll_s: float = 0.02) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        if proc.poll() is not None:
            return False
        time.sleep(poll_s)
    return pred()


def play_through_node(reader, inp: ReplayInputs, grid, model: str | Path, params_file: str | Path | None,
                      num_threads: int = 0, timeout_s: float = 60.0, rate: float = 1.0, max_frames: int | None = None,
                      log=print) -> LiveResult:
    """Play ``inp``'s camera stream from the open ``reader`` into a fresh node and record its outputs.

    Args:
        grid: the model grid (only for :func:`iter_frames`; images are not decoded here).
        model: the ``.onnx`` the node loads; ``params_file``: its ``--params-file`` (None: defaults).
        num_threads: the node's ``num_threads``; ``rate``: playback speed factor (1 = recorded rate).
        timeout_s: how long to wait for the node to subscribe, and again for its first answer.
    Raises:
        InputError: rclpy is missing, the node exits, never subscribes or never answers.
    """
    try:
        import rclpy
        from nav_msgs.msg import OccupancyGrid
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import CameraInfo, CompressedImage, Image
    except ImportError as exc:
        raise InputError(f"--through-node needs rclpy and the ROS 2 Jazzy messages ({exc}); "
                         "install the 'ros' extra or run without --through-node") from None
    if rate <= 0:
        raise InputError(f"--rate must be > 0, got {rate}")
    domain = replay_domain_id()
    ns = f"/skyeye_replay_{os.getpid()}"
    args = ["--ros-args"]
    if params_file is not None:
        args += ["--params-file", str(params_file)]
    args += ["-p", f"model:={Path(model).resolve()}", "-p", f"image_transport:={'compressed' if inp.compressed else 'raw'}",
             "-p", f"num_threads:={int(num_threads)}", "-r", f"__ns:={ns}"]
    # A recording is played losslessly: the node's camera subscriptions are made reliable (its default is
    # best-effort, which may lose fragments of large images even on localhost).
    img_topic = f"{ns}/image/compressed" if inp.compressed else f"{ns}/image"
    for topic in (img_topic, f"{ns}/camera_info"):
        args += ["-p", f"qos_overrides.{topic}.subscription.reliability:=reliable"]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1", RCUTILS_LOGGING_BUFFERED_STREAM="0")
    log_file = Path(tempfile.mkstemp(prefix="skyeye_replay_node_", suffix=".log")[1])
    result = LiveResult()
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    executor = SingleThreadedExecutor(context=ctx)
    stop = threading.Event()
    spinner = None
    with open(log_file, "w") as log_fh:
        proc = subprocess.Popen(node_command() + args, env=env, stdout=log_fh, stderr=subprocess.STDOUT, text=True)
    try:
        node = Node("skyeye_replay_player", namespace=ns, context=ctx)
        qos_in = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
        img_type = CompressedImage if inp.compressed else Image
        pub_img = node.create_publisher(img_type, img_topic, qos_in)
        pub_info = node.create_publisher(CameraInfo, f"{ns}/camera_info", qos_in)
        rec = _Recorder()
        qos_out = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        for rel, bag_topic, mtype in (("bev/semantic_grid", SEMANTIC_TOPIC, OccupancyGrid),
                                      ("bev/occupancy_grid", OCCUPANCY_TOPIC, OccupancyGrid),
                                      ("bev/color", COLOR_TOPIC, Image)):
            node.create_subscription(mtype, f"{ns}/{rel}", rec.callback(bag_topic), qos_out, raw=True)
        executor.add_node(node)
        def spin() -> None:
            while not stop.is_set():
                executor.spin_once(timeout_sec=0.05)

        spinner = threading.Thread(target=spin, name="replay-executor", daemon=True)
        spinner.start()

        def fail(what: str) -> InputError:
            code = proc.poll()
            state = f"exited with status {code}" if code is not None else "is running"
            return InputError(f"skyeye_bev_node {what} (it {state}; last log line: {_last_line(_tail(log_file))})")

        connected = lambda: pub_img.get_subscription_count() >= 1 and pub_info.get_subscription_count() >= 1
        if not _wait(connected, timeout_s, proc):
            raise fail(f"did not subscribe to {img_topic} and {ns}/camera_info within {timeout_s:.0f} s")
        frames = iter_frames(reader, inp, grid, decode=False, max_frames=max_frames)
        first = next(frames, None)
        if first is None:
            raise InputError(f"bag {inp.bag}: no camera frame with a CameraInfo on {inp.camera_info_topic}")
        end = time.monotonic() + timeout_s
        while not rec.has(first.stamp_ns):
            if time.monotonic() > end or proc.poll() is not None:
                raise fail(f"never answered: no bev/semantic_grid within {timeout_s:.0f} s of the first frame")
            pub_info.publish(first.info_raw)
            pub_img.publish(first.raw)
            _wait(lambda: rec.has(first.stamp_ns), 1.0, proc)
        log(f"replay: skyeye_bev_node answered (domain {domain}, namespace {ns}); playing "
            f"{inp.num_images} frames at {rate:g}x the recorded rate")
        time.sleep(0.3)  # stragglers of the warm-up resends
        rec.clear()
        sent: dict[int, float] = {}
        t0 = time.monotonic()
        s0 = first.stamp_ns
        for frame in [first, *frames]:
            target = t0 + (frame.stamp_ns - s0) / 1e9 / rate
            delay = target - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            pub_info.publish(frame.info_raw)
            pub_img.publish(frame.raw)
            sent[frame.stamp_ns] = time.monotonic()
            if proc.poll() is not None:
                raise fail("stopped during playback")
        result.published = len(sent)
        lat = [rec.arrival[s] - sent[s] for s in sent if s in rec.arrival]
        grace = max(3.0, 5 * float(np.percentile(lat, 95)) if lat else 3.0)
        last = sorted(sent)[-1]
        _wait(lambda: rec.has(last), grace, proc)
        time.sleep(0.2)  # the occupancy grid and colour picture of the last frame
        result.wall_s = time.monotonic() - t0
        with rec.lock:
            for s in sent:
                if s in rec.arrival and SEMANTIC_TOPIC in rec.outputs.get(s, {}):
                    result.outputs[s] = dict(rec.outputs[s])
                    result.latency_ms[s] = (rec.arrival[s] - sent[s]) * 1e3
        result.dropped = result.published - len(result.outputs)
        if not result.outputs:
            raise fail(f"never answered during playback: none of {result.published} frames got a bev/semantic_grid")
    finally:
        stop.set()
        if spinner is not None:
            spinner.join(timeout=5.0)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=15.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        rclpy.try_shutdown(context=ctx)
        executor.shutdown(timeout_sec=1.0)
        result.node_log = _tail(log_file, 40)
        log_file.unlink(missing_ok=True)
    return result
